"""The corrected per-scan trajectory as TUM text (``t x y z qx qy qz qw`` a line, no header)."""

from __future__ import annotations

from mapping.io.tum import Trajectory, format_tum_line


def tum_text(traj: Trajectory) -> str:
    """The same text ``semmap map --trajectory`` writes (:func:`mapping.io.tum.write_tum`)."""
    return "".join(format_tum_line(float(t), p) + "\n" for t, p in zip(traj.t, traj.poses, strict=True))
