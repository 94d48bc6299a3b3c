"""Compiled pairing and linearisation of one ICP iteration (:func:`mapping.filter.scan_matching._linearise`).

For each current point already rotated by the pose (``rp``, numpy's ``cur @ R.T``: that product stays in numpy,
whose BLAS may round it with fused multiply-adds a compiled loop would not use), the point at the pose
``q = rp + t``, its nearest reference point strictly within ``max_dist`` (as ``cKDTree.query(q, k=1,
distance_upper_bound=max_dist)``: squared distance ``dx² + dy²`` below ``max_dist²``), and for the pairs whose
reference normal is valid the point-to-line residual ``nᵀ(q − r)``, the Jacobian row ``(n_x, n_y, nᵀ R'p)`` and the
Huber weight: the same float operations in the same order as the numpy version kept beside it
(``scan_matching._linearise_numpy``), so the two agree bit for bit (tested on random and lattice clouds). The
nearest neighbour comes from a uniform grid of the reference points (:func:`build_grid`, made once per reference)
instead of the KD-tree: the same point, the nearest one, unless two reference points lie at exactly the same
distance (the grid then takes the lower index, the KD-tree whichever its traversal meets first).

Compiled because the numpy version spent over half its time in the KD-tree's query and most of the rest in some
fifteen small array operations per iteration, about 0.1 ms for 120 points: the laser odometry
(``nodes.scan_odometry``) runs ten such iterations for each of about five scans per node.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

CELL_M = 0.25  # grid cell, metres (grown for a sparse, wide reference so the grid has at most ~4 cells a point)


@njit(cache=True, nogil=True)
def build_grid(pts: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:  # pragma: no cover
    """A uniform grid over ``pts`` ``(n, 2)``: ``geom`` = (origin x, origin y, cell size, nx, ny), ``start``
    (``nx·ny + 1``: the points of cell ``c = ix·ny + iy`` are ``order[start[c]:start[c + 1]]``, ascending) and
    ``order``."""
    n = pts.shape[0]
    lox, loy, hix, hiy = np.inf, np.inf, -np.inf, -np.inf
    for i in range(n):
        lox = min(lox, pts[i, 0])
        loy = min(loy, pts[i, 1])
        hix = max(hix, pts[i, 0])
        hiy = max(hiy, pts[i, 1])
    cell = CELL_M
    while True:
        nx = int((hix - lox) / cell) + 1
        ny = int((hiy - loy) / cell) + 1
        if nx * ny <= 4 * n + 1024:
            break
        cell *= 2.0
    cid = np.empty(n, dtype=np.int64)
    count = np.zeros(nx * ny + 1, dtype=np.int64)
    for i in range(n):
        ix = min(int((pts[i, 0] - lox) / cell), nx - 1)
        iy = min(int((pts[i, 1] - loy) / cell), ny - 1)
        cid[i] = ix * ny + iy
        count[cid[i] + 1] += 1
    start = np.cumsum(count)
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):  # ascending point index within each cell
        order[fill[cid[i]]] = i
        fill[cid[i]] += 1
    geom = np.array([lox, loy, cell, float(nx), float(ny)])
    return geom, start, order


@njit(cache=True, nogil=True, inline="always")
def _nearest(qx: float, qy: float, pts: NDArray[np.float64], geom: NDArray[np.float64], start: NDArray[np.int64],
             order: NDArray[np.int64], r2: float, reach: float) -> int:  # pragma: no cover
    """Index of ``pts``' nearest point to ``(qx, qy)`` with squared distance below ``r2`` (lowest index on a tie),
    −1 if none; ``reach`` ≥ √r2, the half-width of the cells searched (one cell more each side, for rounding)."""
    lox, loy, cell = geom[0], geom[1], geom[2]
    nx, ny = int(geom[3]), int(geom[4])
    x0 = math.floor((qx - reach - lox) / cell) - 1
    x1 = math.floor((qx + reach - lox) / cell) + 1
    y0 = math.floor((qy - reach - loy) / cell) - 1
    y1 = math.floor((qy + reach - loy) / cell) + 1
    if x1 < 0 or y1 < 0 or x0 >= nx or y0 >= ny:
        return -1
    x0, y0 = max(int(x0), 0), max(int(y0), 0)
    x1, y1 = min(int(x1), nx - 1), min(int(y1), ny - 1)
    best, best_d = -1, r2
    for ix in range(x0, x1 + 1):
        for iy in range(y0, y1 + 1):
            c = ix * ny + iy
            for s in range(start[c], start[c + 1]):
                j = order[s]
                dx = qx - pts[j, 0]
                dy = qy - pts[j, 1]
                d = dx * dx + dy * dy
                if d < best_d or (d == best_d and best >= 0 and j < best):
                    best, best_d = j, d
    return best


@njit(cache=True, nogil=True)
def pair_and_linearise(
    rp: NDArray[np.float64], tx: float, ty: float, pts: NDArray[np.float64], normals: NDArray[np.float64],
    normal_ok: NDArray[np.bool_], geom: NDArray[np.float64], start: NDArray[np.int64], order: NDArray[np.int64],
    max_dist: float, huber_delta: float,
) -> tuple[int, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:  # pragma: no cover
    """For the rotated points ``rp`` at translation ``(tx, ty)``: the number paired within ``max_dist`` (any normal),
    and for those paired with a valid normal, in point order, the Jacobian ``(m, 3)``, residuals and Huber weights."""
    n = rp.shape[0]
    r2 = max_dist * max_dist
    jac = np.empty((n, 3))
    res = np.empty(n)
    w = np.empty(n)
    paired = 0
    m = 0
    for i in range(n):
        qx = rp[i, 0] + tx
        qy = rp[i, 1] + ty
        j = _nearest(qx, qy, pts, geom, start, order, r2, max_dist)
        if j < 0:
            continue
        paired += 1
        if not normal_ok[j]:
            continue
        n0, n1 = normals[j, 0], normals[j, 1]
        e = n0 * (qx - pts[j, 0]) + n1 * (qy - pts[j, 1])
        res[m] = e
        jac[m, 0] = n0
        jac[m, 1] = n1
        jac[m, 2] = n0 * (-rp[i, 1]) + n1 * rp[i, 0]
        a = abs(e)
        w[m] = 1.0 if a <= huber_delta else huber_delta / max(a, 1e-12)
        m += 1
    return paired, jac[:m], res[:m], w[:m]
