"""Absolute and relative trajectory error (ATE, RPE) of an estimated trajectory against truth.

ATE (Sturm et al. 2012, planar): the estimate is first aligned to the truth by the SE(2)
transform minimising Σ‖R p_i + τ − q_i‖² (closed-form 2-D Kabsch, no scale), then the
position residuals are summarised. RPE: for each pose i, the first later pose j whose true
travelled distance (or elapsed time) reaches Δ; the error of the pair is
(q_i⁻¹ ⊕ q_j)⁻¹ ⊕ (p_i⁻¹ ⊕ p_j). RPE needs no alignment.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict

from mapping.evaluation.association import lookup_poses
from mapping.evaluation.relations import ErrorStats
from mapping.geometry import between, compose, wrap_angle
from mapping.io.tum import Trajectory


def align_se2(source_xy: NDArray[np.float64], target_xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """Pose ``(tx, ty, theta)`` of the least-squares rigid map ``source ↦ target`` for ``(N, 2)`` points."""
    p = np.asarray(source_xy, dtype=float).reshape(-1, 2)
    q = np.asarray(target_xy, dtype=float).reshape(-1, 2)
    if len(p) == 0:
        raise ValueError("cannot align zero points")
    pc, qc = p.mean(axis=0), q.mean(axis=0)
    a, b = (p - pc).T
    c, d = (q - qc).T
    # Maximise Σ q'ᵀ R(θ) p' = cosθ·Σ(ca + db) + sinθ·Σ(da − cb).
    theta = math.atan2(float(np.sum(d * a - c * b)), float(np.sum(c * a + d * b)))
    rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    tau = qc - rot @ pc
    return np.array([tau[0], tau[1], theta])


class AbsoluteError(BaseModel):
    """ATE after SE(2) alignment: position error (m) and heading error (deg)."""

    model_config = ConfigDict(frozen=True)

    poses: int
    alignment: tuple[float, float, float]
    translation_m: ErrorStats
    rotation_deg: ErrorStats


class RelativeError(BaseModel):
    """RPE over steps of ``delta`` ``unit``: translation (m) and rotation (deg) of the step error."""

    model_config = ConfigDict(frozen=True)

    delta: float
    unit: Literal["m", "s"]
    pairs: int
    translation_m: ErrorStats
    rotation_deg: ErrorStats


class TrajectoryError(BaseModel):
    """ATE and RPE of one trajectory against a tour's truth; ``missing`` estimated poses had no truth."""

    model_config = ConfigDict(frozen=True)

    estimated: int
    matched: int
    missing: int
    ate: AbsoluteError
    rpe: RelativeError


def _rot_deg(theta: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.degrees(np.abs(np.asarray(wrap_angle(theta)).reshape(-1)))


def absolute_error(estimate: NDArray[np.float64], truth: NDArray[np.float64]) -> AbsoluteError:
    """ATE of matched ``(N, 3)`` pose arrays (same order)."""
    align = align_se2(estimate[:, :2], truth[:, :2])
    aligned = compose(align, estimate)
    trans = np.hypot(*(aligned[:, :2] - truth[:, :2]).T)
    rot = _rot_deg(aligned[:, 2] - truth[:, 2])
    return AbsoluteError(
        poses=len(estimate),
        alignment=(float(align[0]), float(align[1]), float(align[2])),
        translation_m=ErrorStats.of(trans),
        rotation_deg=ErrorStats.of(rot),
    )


def rpe_pairs(
    t: NDArray[np.float64], truth: NDArray[np.float64], *, delta: float, unit: Literal["m", "s"]
) -> NDArray[np.int64]:
    """Index pairs ``(M, 2)``: for each i the first j > i with true travel (or time) from i ≥ ``delta``."""
    if unit == "m":
        step = np.hypot(*np.diff(truth[:, :2], axis=0).T)
        s = np.concatenate([[0.0], np.cumsum(step)])
    else:
        s = np.asarray(t, dtype=float)
    j = np.searchsorted(s, s + delta, side="left")
    i = np.arange(len(s))
    ok = j < len(s)
    return np.stack([i[ok], j[ok]], axis=1).astype(np.int64)


def relative_error(
    t: NDArray[np.float64],
    estimate: NDArray[np.float64],
    truth: NDArray[np.float64],
    *,
    delta: float = 1.0,
    unit: Literal["m", "s"] = "m",
) -> RelativeError:
    """RPE of matched ``(N, 3)`` pose arrays stamped ``t``."""
    pairs = rpe_pairs(t, truth, delta=delta, unit=unit)
    i, j = pairs[:, 0], pairs[:, 1]
    err = between(between(truth[i], truth[j]), between(estimate[i], estimate[j])).reshape(-1, 3)
    return RelativeError(
        delta=delta,
        unit=unit,
        pairs=len(pairs),
        translation_m=ErrorStats.of(np.hypot(err[:, 0], err[:, 1])),
        rotation_deg=ErrorStats.of(_rot_deg(err[:, 2])),
    )


def trajectory_error(
    estimate: Trajectory,
    truth: Trajectory,
    *,
    delta: float = 1.0,
    unit: Literal["m", "s"] = "m",
    exact_tolerance: float = 1e-4,
    interpolation_gap: float = 0.5,
) -> TrajectoryError:
    """ATE and RPE of ``estimate`` against ``truth``, looked up at the estimate's stamps."""
    assoc = lookup_poses(truth, estimate.t, exact_tolerance=exact_tolerance, interpolation_gap=interpolation_gap)
    ok = assoc.found
    if not ok.any():
        raise ValueError("no estimated pose has a truth pose at its time")
    est, tru, t = estimate.poses[ok], assoc.poses[ok], estimate.t[ok]
    return TrajectoryError(
        estimated=len(estimate),
        matched=int(ok.sum()),
        missing=int((~ok).sum()),
        ate=absolute_error(est, tru),
        rpe=relative_error(t, est, tru, delta=delta, unit=unit),
    )
