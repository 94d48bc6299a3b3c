"""Where the benchmarks read real data from: ``$SEMMAP_DATA``, else ``shared/data`` beside the checkout.

The same rule as the library's (:func:`mapping.simulation.ipa_floor.default_data_dir`), reused so that one
place decides it.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from pathlib import Path

from mapping.simulation.ipa_floor import default_data_dir


def data_root() -> Path:
    """The shared read-only data folder (it may not exist: callers skip or exit with a message)."""
    return default_data_dir()


def slam_logs(arg: str, known: Iterable[str], *, unknown: str = "is not a benchmark log") -> list[str]:
    """The comma-separated ``--logs`` value as names, each checked against ``known``; exits naming a bad one
    (``--logs: 'x' <unknown> (one of …)``) and when the SLAM benchmark data folder is absent."""
    names, allowed = [s for s in arg.split(",") if s], sorted(known)
    for name in names:
        if name not in allowed:
            raise SystemExit(f"--logs: {name!r} {unknown} (one of {', '.join(allowed)})")
    if not (data_root() / "carmen_slam_benchmark").is_dir():
        sys.exit(f"real data not found at {data_root()}: set SEMMAP_DATA")
    return names
