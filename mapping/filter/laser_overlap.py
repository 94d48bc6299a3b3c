"""Laser point overlap between topology nodes: the similarity matrix of region bisection.

ICRA 2014 §IV-A.1 builds the spectral-clustering similarity "using the laser point overlap between
each pair of nodes in the region", after Blanco et al. (2006). Here the directed overlap
``f(i→j)`` is the fraction of scan ``i``'s points that have a point of scan ``j`` within ``radius``
once both are placed at their node poses, and the similarity is its symmetrisation
``S_ij = (f(i→j) + f(j→i)) / 2`` (Blanco et al. do not fix the symmetrisation; the mean keeps a small
scan seen inside a big one from counting as a full match). ``S_ii = 1``.

Each scan's KD-tree is built in its own node frame, so trees stay valid when the pose graph moves the
nodes: points of ``i`` are mapped into ``j``'s frame with ``between(pose_j, pose_i)`` before the query.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from mapping.geometry import between, transform_points

FloatArray = NDArray[np.float64]


class NodeScan:
    """One node's scan in its own frame, with a KD-tree and the radius of its bounding circle."""

    __slots__ = ("points", "tree", "extent")

    def __init__(self, points: ArrayLike) -> None:
        self.points: FloatArray = np.asarray(points, dtype=float).reshape(-1, 2)
        self.tree: cKDTree | None = cKDTree(self.points) if len(self.points) else None
        self.extent: float = float(np.sqrt((self.points**2).sum(axis=1)).max()) if len(self.points) else 0.0


def _as_scans(points: Sequence[ArrayLike | NodeScan]) -> list[NodeScan]:
    return [p if isinstance(p, NodeScan) else NodeScan(p) for p in points]


def directed_overlap(a: NodeScan, pose_a: ArrayLike, b: NodeScan, pose_b: ArrayLike, *, radius: float) -> float:
    """``f(a→b)``: fraction of ``a``'s points within ``radius`` of a point of ``b``."""
    if b.tree is None or len(a.points) == 0:
        return 0.0
    pa, pb = np.asarray(pose_a, dtype=float), np.asarray(pose_b, dtype=float)
    # Bounding circles that cannot touch: no overlap, skip the query.
    if np.hypot(*(pa[:2] - pb[:2])) > a.extent + b.extent + radius:
        return 0.0
    in_b = transform_points(between(pb, pa), a.points)
    d, _ = b.tree.query(in_b, k=1, distance_upper_bound=radius)
    return float(np.isfinite(d).mean())


def overlap_row(
    points: Sequence[ArrayLike | NodeScan],
    poses: ArrayLike,
    new_points: ArrayLike | NodeScan,
    new_pose: ArrayLike,
    *,
    radius: float,
) -> FloatArray:
    """Similarity ``(K,)`` of one new node against ``K`` existing nodes (for growing the matrix by a row)."""
    scans = _as_scans(points)
    new = new_points if isinstance(new_points, NodeScan) else NodeScan(new_points)
    ps = np.asarray(poses, dtype=float).reshape(-1, 3)
    if len(ps) != len(scans):
        raise ValueError(f"poses: {len(ps)} poses for {len(scans)} scans")
    row = np.empty(len(scans))
    for j, (s, p) in enumerate(zip(scans, ps)):
        row[j] = 0.5 * (
            directed_overlap(new, new_pose, s, p, radius=radius) + directed_overlap(s, p, new, new_pose, radius=radius)
        )
    return row


def overlap_similarity(
    points: Sequence[ArrayLike | NodeScan], poses: ArrayLike, *, radius: float
) -> FloatArray:
    """Symmetric ``(K, K)`` similarity in ``[0, 1]`` with ones on the diagonal.

    ``points[i]`` is node ``i``'s scan ``(n_i, 2)`` in its node frame (or a prepared :class:`NodeScan`,
    to reuse its tree); ``poses`` ``(K, 3)`` the node poses in the map frame.
    """
    scans = _as_scans(points)
    ps = np.asarray(poses, dtype=float).reshape(-1, 3)
    k = len(scans)
    if len(ps) != k:
        raise ValueError(f"poses: {len(ps)} poses for {k} scans")
    f = np.eye(k)
    for i in range(k):
        for j in range(k):
            if i != j:
                f[i, j] = directed_overlap(scans[i], ps[i], scans[j], ps[j], radius=radius)
    s = 0.5 * (f + f.T)
    np.fill_diagonal(s, 1.0)
    return s
