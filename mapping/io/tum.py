"""TUM trajectory files: one pose per line, ``t x y z qx qy qz qw`` (the format ``evo`` reads).

semmap is planar: ``z`` is written as 0 and the rotation is a yaw quaternion
(:func:`mapping.geometry.yaw_to_quaternion`); on reading, ``z`` is ignored and the yaw is
extracted with :func:`mapping.geometry.quaternion_to_yaw`. Numbers are written with a fixed
number of decimals (≥ 6, default 9) so a trajectory's bytes depend only on its values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mapping.errors import InputError
from mapping.io.numeric_lines import numeric_rows
from mapping.geometry import quaternion_to_yaw, wrap_angle, yaw_to_quaternion
from mapping.io.truth import Truth, read_truth

FloatArray = NDArray[np.float64]
TUM_FIELDS = ("t", "x", "y", "z", "qx", "qy", "qz", "qw")


@dataclass(frozen=True)
class Trajectory:
    """Stamped planar poses: ``t`` ``(N,)`` non-decreasing seconds, ``poses`` ``(N, 3)`` as ``(x, y, theta)``."""

    t: FloatArray
    poses: FloatArray

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float).reshape(-1)
        poses = np.asarray(self.poses, dtype=float).reshape(-1, 3)
        if len(t) != len(poses):
            raise ValueError(f"{len(t)} stamps but {len(poses)} poses")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(poses))):
            raise ValueError("stamps and poses must be finite")
        if np.any(np.diff(t) < 0.0):
            raise ValueError("stamps must be non-decreasing")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "poses", poses)

    def __len__(self) -> int:
        return len(self.t)


def format_tum_line(t: float, pose: FloatArray, *, decimals: int = 9) -> str:
    """One TUM line for planar pose ``(x, y, theta)`` at time ``t``."""
    qx, qy, qz, qw = yaw_to_quaternion(float(pose[2]))
    vals = (t, pose[0], pose[1], 0.0, qx, qy, qz, qw)
    # "+ 0.0" turns -0.0 into 0.0 so equal values always give equal bytes.
    return " ".join(f"{float(v) + 0.0:.{decimals}f}" for v in vals)


def write_tum(path: str | Path, trajectory: Trajectory, *, decimals: int = 9) -> Path:
    """Write ``trajectory`` as a TUM file (no header: ``evo`` and most tools expect none)."""
    if decimals < 6:
        raise ValueError("TUM files keep at least 6 decimals (the contract's timestamp precision)")
    p = Path(path)
    with p.open("w") as fh:
        for t, pose in zip(trajectory.t, trajectory.poses, strict=True):
            fh.write(format_tum_line(float(t), pose, decimals=decimals) + "\n")
    return p


def read_tum(path: str | Path) -> Trajectory:
    """Read a TUM file; blank lines and ``#`` comments are skipped. Errors name file, line and field."""
    p = Path(path)
    ts: list[float] = []
    poses: list[tuple[float, float, float]] = []
    for lineno, vals in numeric_rows(p, TUM_FIELDS, commas=True):
        t, x, y, _z, qx, qy, qz, qw = vals
        norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        if norm < 1e-9:
            raise InputError(p, lineno, "qw", "zero quaternion")
        if ts and t < ts[-1]:
            raise InputError(p, lineno, "t", f"time goes backwards ({t!r} after {ts[-1]!r})")
        ts.append(t)
        poses.append((x, y, quaternion_to_yaw(qx / norm, qy / norm, qz / norm, qw / norm)))
    if not ts:
        raise InputError(p, 0, "", "no poses")
    return Trajectory(np.array(ts), np.array(poses))


def truth_trajectory(truth: Truth) -> Trajectory:
    """The true base poses of a tour as a trajectory (one pose per truth record)."""
    poses = truth.poses()
    poses[:, 2] = wrap_angle(poses[:, 2])
    return Trajectory(truth.t.copy(), poses)


def export_truth(tour: str | Path, out: str | Path, *, decimals: int = 9) -> Path:
    """Write ``TOUR/truth.jsonl`` (or a truth file) as TUM, so ``evo`` users can check it."""
    return write_tum(out, truth_trajectory(read_truth(tour)), decimals=decimals)
