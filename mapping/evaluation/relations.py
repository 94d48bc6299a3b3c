"""The relations metric of Kümmerle et al. 2009 ("On measuring the accuracy of SLAM algorithms").

A relation δ*_ij is the true pose at ``t2`` in the robot frame at ``t1``. For an estimated
trajectory, δ_ij = x_i⁻¹ ⊕ x_j, and the error of the relation is δ_ij ⊖ δ*_ij = δ*_ij⁻¹ ⊕ δ_ij
(their relation error); we report its translational norm (m) and absolute rotation (deg), as mean ± std
(population std, ddof = 0), max, and also the means of the squares, which their metric ε(δ) averages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict

from mapping.errors import InputError
from mapping.io.numeric_lines import numeric_rows
from mapping.evaluation.association import lookup_poses
from mapping.geometry import between, wrap_angle
from mapping.io.tum import Trajectory

RELATION_FIELDS = ("t1", "t2", "x", "y", "z", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class Relations:
    """``t1``, ``t2`` ``(M,)`` and ``delta`` ``(M, 3)`` = pose at t2 in the frame at t1 (x, y, yaw)."""

    t1: NDArray[np.float64]
    t2: NDArray[np.float64]
    delta: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.t1)


def read_relations(path: str | Path) -> Relations:
    """Read ``t1 t2 x y z roll pitch yaw`` lines (``#`` lines and blanks skipped).

    semmap is planar, so ``z``, ``roll`` and ``pitch`` are read and ignored (0 in every
    benchmark file). Errors name file, line and field.
    """
    p = Path(path)
    rows = [vals for _, vals in numeric_rows(p, RELATION_FIELDS)]
    if not rows:
        raise InputError(p, 0, "", "no relations")
    a = np.array(rows)
    return Relations(a[:, 0].copy(), a[:, 1].copy(), a[:, [2, 3, 7]].copy())


def relations_from_trajectory(trajectory: Trajectory, pairs: NDArray[np.int64]) -> Relations:
    """Relations composed exactly from ``trajectory`` for index pairs ``(M, 2)`` (for tests and synthetic truth)."""
    i, j = pairs[:, 0], pairs[:, 1]
    return Relations(trajectory.t[i].copy(), trajectory.t[j].copy(), between(trajectory.poses[i], trajectory.poses[j]))


class ErrorStats(BaseModel):
    """mean ± std (ddof 0), max, mean of squares and RMS of one error component; ``None`` when there are no values."""

    model_config = ConfigDict(frozen=True)

    mean: float | None
    std: float | None
    max: float | None
    mean_squared: float | None
    rms: float | None

    @classmethod
    def of(cls, values: NDArray[np.float64]) -> ErrorStats:
        if len(values) == 0:
            return cls(mean=None, std=None, max=None, mean_squared=None, rms=None)
        sq = float(np.mean(values**2))
        return cls(
            mean=float(np.mean(values)),
            std=float(np.std(values)),
            max=float(np.max(values)),
            mean_squared=sq,
            rms=math.sqrt(sq),
        )


class RelationsError(BaseModel):
    """Result of :func:`relations_error`: translational (m) and rotational (deg) error statistics."""

    model_config = ConfigDict(frozen=True)

    relations: int
    used: int
    missing: int
    interpolated: int
    translation_m: ErrorStats
    rotation_deg: ErrorStats
    #: Up to 20 ``(t1, t2)`` of relations that could not be matched, for the report.
    missing_examples: list[tuple[float, float]]


def relation_errors(
    trajectory: Trajectory,
    relations: Relations,
    *,
    exact_tolerance: float = 1e-4,
    interpolation_gap: float = 0.5,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """Per relation error ``(M, 3)`` = δ_est ⊖ δ_true (NaN where missing), ``used`` and ``interpolated`` masks."""
    a1 = lookup_poses(trajectory, relations.t1, exact_tolerance=exact_tolerance, interpolation_gap=interpolation_gap)
    a2 = lookup_poses(trajectory, relations.t2, exact_tolerance=exact_tolerance, interpolation_gap=interpolation_gap)
    used = a1.found & a2.found
    err = np.full((len(relations), 3), np.nan)
    if used.any():
        est = between(a1.poses[used], a2.poses[used])
        err[used] = between(relations.delta[used], est)
    return err, used, (a1.interpolated | a2.interpolated) & used


def relations_error(
    trajectory: Trajectory,
    relations: Relations,
    *,
    exact_tolerance: float = 1e-4,
    interpolation_gap: float = 0.5,
) -> RelationsError:
    """Kümmerle et al. 2009 relations error of ``trajectory``; unmatched relations are counted, not guessed."""
    err, used, interp = relation_errors(
        trajectory, relations, exact_tolerance=exact_tolerance, interpolation_gap=interpolation_gap
    )
    e = err[used]
    trans = np.hypot(e[:, 0], e[:, 1])
    rot = np.degrees(np.abs(np.asarray(wrap_angle(e[:, 2])).reshape(-1)))
    miss = np.flatnonzero(~used)
    return RelationsError(
        relations=len(relations),
        used=int(used.sum()),
        missing=int(len(miss)),
        interpolated=int(interp.sum()),
        translation_m=ErrorStats.of(trans),
        rotation_deg=ErrorStats.of(rot),
        missing_examples=[(float(relations.t1[k]), float(relations.t2[k])) for k in miss[:20]],
    )
