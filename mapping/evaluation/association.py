"""Looking a trajectory up at given times: exact stamps, else SE(2) interpolation, else missing.

Used by the relations metric (Kümmerle et al. 2009), whose timestamps are those of the scans,
and by ATE/RPE against a tour's truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mapping.geometry import between, interpolate
from mapping.io.tum import Trajectory


@dataclass(frozen=True)
class Association:
    """Poses ``(M, 3)`` at the queried times; ``found`` / ``interpolated`` are ``(M,)`` masks.

    Rows that were not found hold NaN.
    """

    poses: NDArray[np.float64]
    found: NDArray[np.bool_]
    interpolated: NDArray[np.bool_]


def lookup_poses(
    trajectory: Trajectory,
    times: ArrayLike,
    *,
    exact_tolerance: float = 1e-4,
    interpolation_gap: float = 0.5,
) -> Association:
    """Pose of ``trajectory`` at each of ``times``.

    A stamp within ``exact_tolerance`` s is taken as it is (the nearest one). Otherwise, when the
    time lies strictly between two stamps at most ``interpolation_gap`` s apart, the pose is
    interpolated along the SE(2) geodesic. Otherwise it is missing: extrapolating, or bridging a
    gap in the estimate, would score poses the method never produced.
    """
    q = np.asarray(times, dtype=float).reshape(-1)
    t = trajectory.t
    n = len(t)
    out = np.full((len(q), 3), np.nan)
    found = np.zeros(len(q), dtype=bool)
    interp = np.zeros(len(q), dtype=bool)
    if n == 0:
        return Association(out, found, interp)
    hi = np.searchsorted(t, q, side="left").clip(0, n - 1)
    lo = (hi - 1).clip(0, n - 1)
    d_hi = np.abs(t[hi] - q)
    d_lo = np.abs(t[lo] - q)
    nearest = np.where(d_lo <= d_hi, lo, hi)
    exact = np.minimum(d_lo, d_hi) <= exact_tolerance
    out[exact] = trajectory.poses[nearest[exact]]
    found[exact] = True
    # Bracketed: t[lo] < q < t[hi], both exist and are close enough together.
    cand = ~exact & (t[lo] < q) & (q < t[hi]) & ((t[hi] - t[lo]) <= interpolation_gap)
    for k in np.flatnonzero(cand):
        i0, i1 = lo[k], hi[k]
        s = (q[k] - t[i0]) / (t[i1] - t[i0])
        out[k] = interpolate(trajectory.poses[i0], trajectory.poses[i1], float(s))
    found[cand] = True
    interp[cand] = True
    return Association(out, found, interp)


def node_pose_residuals(
    trajectory: Trajectory, node_t: ArrayLike, node_poses: ArrayLike, *, exact_tolerance: float = 1e-4
) -> NDArray[np.float64]:
    """Per node ``(N, 2)``: translation (m) and |rotation| (rad) between the trajectory at the node's ``t``
    and the node's pose; NaN where the trajectory has no stamp within ``exact_tolerance``.

    The contract (``shared/spec/semantic-map.md``) says the exported trajectory's pose at a node's
    ``t`` equals that node's ``pose``; this is the check (no interpolation: the node is a scan).
    """
    a = lookup_poses(trajectory, node_t, exact_tolerance=exact_tolerance, interpolation_gap=0.0)
    d = between(np.asarray(node_poses, dtype=float).reshape(-1, 3), a.poses)
    return np.column_stack([np.hypot(d[:, 0], d[:, 1]), np.abs(d[:, 2])])
