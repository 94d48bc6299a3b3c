"""The area a node's laser has sensed, and the overlap of two such areas (region similarity, §IV-A.1).

Deviation from the paper (documented in docs/semantic-graph.md): the paper builds the
bisection's similarity matrix from the laser *point* overlap of single node scans (Blanco et
al.). With a forward-facing 180° laser, the scans taken entering and leaving one room look
in opposite directions and share almost no points, so a room visit is cut in two; and
endpoints near a doorway are shared by both rooms. Here each node carries the free space
sensed by *all* scans between it and the next node (registered to the node, so a turn on the
spot sweeps the room), rasterised in the node frame, and two nodes are similar by the Dice
overlap of their sensed areas. Blanco et al. (2006) use this sensed-space overlap as their
similarity for grid observations; it separates rooms at doorways because the area seen
through a door is small.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mapping.geometry import between, transform_points

FloatArray = NDArray[np.float64]


@dataclass
class SensedArea:
    """Free cells sensed around one node: a boolean raster in the node frame and its cell centres."""

    origin: FloatArray  # (2,) node-frame coordinates of cell (0, 0)'s corner
    resolution: float
    grid: NDArray[np.bool_]  # (nx, ny)
    centres: FloatArray  # (m, 2) centres of the free cells, node frame

    @property
    def area(self) -> float:
        return float(len(self.centres)) * self.resolution**2

    def contains(self, pts: FloatArray) -> NDArray[np.bool_]:
        """True where node-frame points ``(k, 2)`` fall in a sensed cell."""
        ij = np.floor((pts - self.origin) / self.resolution).astype(np.int64)
        nx, ny = self.grid.shape
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < nx) & (ij[:, 1] >= 0) & (ij[:, 1] < ny)
        out = np.zeros(len(pts), dtype=bool)
        out[ok] = self.grid[ij[ok, 0], ij[ok, 1]]
        return out


def free_space_samples(origin: ArrayLike, endpoints: FloatArray, *, step: float, max_range: float) -> FloatArray:
    """Points every ``step`` metres along each beam from ``origin`` (2,) to its endpoint, clipped to ``max_range``."""
    o = np.asarray(origin, dtype=float)[:2]
    if len(endpoints) == 0:
        return np.zeros((0, 2))
    d = endpoints - o
    length = np.hypot(d[:, 0], d[:, 1])
    scale = np.minimum(length, max_range) / np.maximum(length, 1e-9)
    d = d * scale[:, None]
    n = int(np.ceil(max_range / step))
    fr = (np.arange(1, n + 1) * step)[None, :] / np.maximum(np.minimum(length, max_range), 1e-9)[:, None]
    keep = fr < 1.0
    pts = o + fr[..., None] * d[:, None, :]
    return pts[keep]


def build_sensed_area(
    views: list[tuple[FloatArray, FloatArray, FloatArray]], *, resolution: float, max_range: float
) -> SensedArea:
    """Raster of the free space of several scans. ``views`` holds, per scan, its pose in the node frame (3,),
    its laser origin in that scan's base frame (2,) and its endpoints in that base frame (m, 2)."""
    samples = []
    for rel, laser_origin, pts in views:
        base = free_space_samples(laser_origin, pts, step=0.5 * resolution, max_range=max_range)
        if len(base):
            samples.append(transform_points(rel, base))
    if not samples:
        return SensedArea(np.zeros(2), resolution, np.zeros((0, 0), bool), np.zeros((0, 2)))
    allp = np.vstack(samples)
    lo = allp.min(axis=0)
    ij = np.floor((allp - lo) / resolution).astype(np.int64)
    shape = tuple((ij.max(axis=0) + 1).tolist())
    grid = np.zeros(shape, dtype=bool)
    grid[ij[:, 0], ij[:, 1]] = True
    cells = np.argwhere(grid)
    centres = lo + (cells + 0.5) * resolution
    return SensedArea(origin=lo, resolution=resolution, grid=grid, centres=centres)


def area_overlap(a: SensedArea, pose_a: ArrayLike, b: SensedArea, pose_b: ArrayLike) -> float:
    """Dice overlap ``2|A∩B| / (|A|+|B|)`` of two sensed areas placed at their node poses, in [0, 1]."""
    na, nb = len(a.centres), len(b.centres)
    if na == 0 or nb == 0:
        return 0.0
    a_in_b = b.contains(transform_points(between(pose_b, pose_a), a.centres)).sum()
    b_in_a = a.contains(transform_points(between(pose_a, pose_b), b.centres)).sum()
    return float((a_in_b + b_in_a) / (na + nb))
