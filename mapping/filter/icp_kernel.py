"""Compiled pairing and linearisation of one ICP iteration (:func:`mapping.filter.scan_matching._linearise`).

For each current point already rotated by the pose (``rp``, numpy's ``cur @ R.T``: that product stays in numpy,
whose BLAS may round it with fused multiply-adds a compiled loop would not use), the point at the pose
``q = rp + t``, its nearest reference point strictly within ``max_dist`` (as ``cKDTree.query(q, k=1,
distance_upper_bound=max_dist)``: squared distance ``dx² + dy²`` below ``max_dist²``), and for the pairs whose
reference normal is valid the point-to-line residual ``nᵀ(q − r)``, the Jacobian row ``(n_x, n_y, nᵀ R'p)`` and the
Huber weight: the same float operations in the same order as the numpy version kept beside it
(``scan_matching._linearise_numpy``), so the two agree bit for bit (tested on random and lattice clouds). The
nearest neighbour comes from a uniform grid of the reference points (:func:`build_grid`, made once per reference)
instead of the KD-tree: the same point, the nearest one, unless two reference points of different coordinates lie
at exactly the same distance, which the KD-tree breaks in its traversal's order: the kernel reports such a tie and
the caller then takes that iteration from the KD-tree. :func:`nearest_k` gives the reference normals' ``k``
nearest neighbours from the same grid, the tied rows flagged likewise.

Compiled because the numpy version spent over half its time in the KD-tree's query and most of the rest in some
fifteen small array operations per iteration, about 0.1 ms for 120 points (the compiled loop about 0.02 ms): the
laser odometry (``nodes.scan_odometry``) runs ten such iterations for each of about five scans per node.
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
             order: NDArray[np.int64], r2: float, reach: float) -> tuple[int, bool]:  # pragma: no cover
    """Index of ``pts``' nearest point to ``(qx, qy)`` with squared distance below ``r2``, −1 if none, and whether
    another point of other coordinates lies at the same distance (a tie the KD-tree may break otherwise);
    ``reach`` > √r2 by more than the rounding of ``dx² + dy²``: the half-width of the cells that can hold it.

    The cells are searched in rings around ``(qx, qy)``'s own, and the search stops once the nearest so far is
    nearer than every cell outside the rings searched (by more than a rounding margin): the point and the tie flag
    of a search of every cell within ``reach`` (a point left out lies strictly farther than the nearest, so it is
    neither nearer nor tied; points of equal coordinates share a cell, searched in ascending index either way)."""
    lox, loy, cell = geom[0], geom[1], geom[2]
    nx, ny = int(geom[3]), int(geom[4])
    x0 = math.floor((qx - reach - lox) / cell)
    x1 = math.floor((qx + reach - lox) / cell)
    y0 = math.floor((qy - reach - loy) / cell)
    y1 = math.floor((qy + reach - loy) / cell)
    if x1 < 0 or y1 < 0 or x0 >= nx or y0 >= ny:
        return -1, False
    x0, y0 = max(int(x0), 0), max(int(y0), 0)
    x1, y1 = min(int(x1), nx - 1), min(int(y1), ny - 1)
    cx = min(max(int(math.floor((qx - lox) / cell)), x0), x1)  # the query's cell, or the nearest searched one
    cy = min(max(int(math.floor((qy - loy) / cell)), y0), y1)
    best, best_d, tie = -1, r2, False
    r = 0
    while True:
        for ix in range(max(cx - r, x0), min(cx + r, x1) + 1):
            edge_x = ix == cx - r or ix == cx + r
            for iy in range(max(cy - r, y0), min(cy + r, y1) + 1):
                if not edge_x and iy != cy - r and iy != cy + r:
                    continue  # inside the ring: searched already
                c = ix * ny + iy
                for s in range(start[c], start[c + 1]):
                    j = order[s]
                    dx = qx - pts[j, 0]
                    dy = qy - pts[j, 1]
                    d = dx * dx + dy * dy
                    if d < best_d:
                        best, best_d, tie = j, d, False
                    elif d == best_d and best >= 0 and (pts[j, 0] != pts[best, 0] or pts[j, 1] != pts[best, 1]):
                        tie = True
        if cx - r <= x0 and cx + r >= x1 and cy - r <= y0 and cy + r >= y1:
            break  # every cell within reach searched
        if best >= 0:
            # the nearest distance from the query to a cell outside the rings (a side clipped at the searched
            # range has none beyond it), less a margin for the rounding of the cells and of dx² + dy²
            gap = math.inf
            if cx - r > x0:
                gap = min(gap, qx - (lox + (cx - r) * cell))
            if cx + r < x1:
                gap = min(gap, lox + (cx + r + 1) * cell - qx)
            if cy - r > y0:
                gap = min(gap, qy - (loy + (cy - r) * cell))
            if cy + r < y1:
                gap = min(gap, loy + (cy + r + 1) * cell - qy)
            gap -= 1e-6 * cell + 1e-9 * (abs(qx) + abs(qy) + abs(lox) + abs(loy))
            if gap > 0.0 and best_d < gap * gap * (1.0 - 1e-9):
                break
        r += 1
    return best, tie


@njit(cache=True, nogil=True)
def pair_and_linearise(
    rp: NDArray[np.float64], tx: float, ty: float, pts: NDArray[np.float64], normals: NDArray[np.float64],
    normal_ok: NDArray[np.bool_], geom: NDArray[np.float64], start: NDArray[np.int64], order: NDArray[np.int64],
    max_dist: float, huber_delta: float,
) -> tuple[int, bool, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:  # pragma: no cover
    """For the rotated points ``rp`` at translation ``(tx, ty)``: the number paired within ``max_dist`` (any normal),
    whether any point's nearest is tied (then the caller asks the KD-tree), and for those paired with a valid
    normal, in point order, the Jacobian ``(m, 3)``, residuals and Huber weights."""
    n = rp.shape[0]
    r2 = max_dist * max_dist
    reach = max_dist * (1.0 + 1e-6) + 1e-9  # a point that passes d² < r2 lies within this of q on each axis
    jac = np.empty((n, 3))
    res = np.empty(n)
    w = np.empty(n)
    paired = 0
    m = 0
    ties = False
    for i in range(n):
        qx = rp[i, 0] + tx
        qy = rp[i, 1] + ty
        j, tie = _nearest(qx, qy, pts, geom, start, order, r2, reach)
        ties |= tie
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
    return paired, ties, jac[:m], res[:m], w[:m]



@njit(cache=True, nogil=True)
def nearest_k(pts: NDArray[np.float64], geom: NDArray[np.float64], start: NDArray[np.int64], order: NDArray[np.int64],
              k: int) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]:  # pragma: no cover
    """Each point's ``k`` nearest points of ``pts`` (itself among them), ``(n, k)`` distances ``√(dx² + dy²)`` and
    indices by increasing distance, as ``cKDTree(pts).query(pts, k=k)`` (``k ≤ n``), and per point whether two
    points of different coordinates tie in distance where the order or the choice of the ``k`` depends on how the
    tie is broken (those rows the caller takes from the KD-tree: its order is its traversal's). The grid's rings
    around the point's cell are searched until the ``k``-th distance is below the distance from the point to any
    cell outside them (by more than a rounding margin, as :func:`_nearest` stops)."""
    n = pts.shape[0]
    lox, loy, cell = geom[0], geom[1], geom[2]
    nx, ny = int(geom[3]), int(geom[4])
    out_d = np.empty((n, k))
    out_i = np.empty((n, k), dtype=np.int64)
    tied = np.zeros(n, dtype=np.bool_)
    bd = np.empty(k)
    bi = np.empty(k, dtype=np.int64)
    last = max(nx, ny)
    for i in range(n):
        qx, qy = pts[i, 0], pts[i, 1]
        cx = min(int((qx - lox) / cell), nx - 1)
        cy = min(int((qy - loy) / cell), ny - 1)
        m = 0
        r = 0
        tie = False
        kth, gone_d = 0, 0.0
        while True:
            for ix in range(max(cx - r, 0), min(cx + r, nx - 1) + 1):
                edge_x = ix == cx - r or ix == cx + r
                for iy in range(max(cy - r, 0), min(cy + r, ny - 1) + 1):
                    if not edge_x and iy != cy - r and iy != cy + r:
                        continue  # inside the ring: searched already
                    c = ix * ny + iy
                    for s in range(start[c], start[c + 1]):
                        j = order[s]
                        dx = qx - pts[j, 0]
                        dy = qy - pts[j, 1]
                        d = dx * dx + dy * dy
                        if m == k:
                            kth = bi[k - 1]
                            if d >= bd[k - 1]:
                                if d == bd[k - 1] and (pts[j, 0] != pts[kth, 0] or pts[j, 1] != pts[kth, 1]):
                                    tie = True  # left out at the k-th distance
                                continue
                            gone_d = bd[k - 1]
                        p = m if m < k else k - 1  # insertion by distance
                        while p > 0 and bd[p - 1] > d:
                            bd[p] = bd[p - 1]
                            bi[p] = bi[p - 1]
                            p -= 1
                        bd[p] = d
                        bi[p] = j
                        if m == k and gone_d == bd[k - 1] and (
                                pts[kth, 0] != pts[bi[k - 1], 0] or pts[kth, 1] != pts[bi[k - 1], 1]):
                            tie = True  # the one pushed out was at the new k-th distance
                        m = min(m + 1, k)
            if r >= last:
                break
            if m == k:
                # the nearest distance from the point to a cell outside the rings searched (a side at the grid's
                # edge has none beyond it), less a margin for the rounding of the cells and of dx² + dy², as in
                # _nearest: a point left out lies strictly farther than the k-th, neither among the k nor tied
                gap = math.inf
                if cx - r > 0:
                    gap = min(gap, qx - (lox + (cx - r) * cell))
                if cx + r < nx - 1:
                    gap = min(gap, lox + (cx + r + 1) * cell - qx)
                if cy - r > 0:
                    gap = min(gap, qy - (loy + (cy - r) * cell))
                if cy + r < ny - 1:
                    gap = min(gap, loy + (cy + r + 1) * cell - qy)
                if gap == math.inf:
                    break  # every cell searched
                gap -= 1e-6 * cell + 1e-9 * (abs(qx) + abs(qy) + abs(lox) + abs(loy))
                if gap > 0.0 and bd[k - 1] < gap * gap * (1.0 - 1e-9):
                    break
            r += 1
        for j in range(k - 1):  # equal distances inside the k: their order
            if bd[j] == bd[j + 1] and (pts[bi[j], 0] != pts[bi[j + 1], 0] or pts[bi[j], 1] != pts[bi[j + 1], 1]):
                tie = True
        tied[i] = tie
        for j in range(k):
            out_d[i, j] = np.sqrt(bd[j])
            out_i[i, j] = bi[j]
    return out_d, out_i, tied
