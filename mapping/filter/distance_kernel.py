"""A compiled exact Euclidean distance transform for the submap verifier's grids
(:mod:`mapping.filter.closure_submaps`: the ambiguity test's likelihood field and the free-space clearance).

``scipy.ndimage.distance_transform_edt`` finds each cell's nearest background cell (Maurer's exact algorithm) and
returns ``√(dx² + dy²)`` to it, the squared distance an exact integer; this computes the same squared distance
exactly, in integers, by Felzenszwalb and Huttenlocher's two passes (the nearest background cell per column, then
the lower envelope of parabolas per row), and takes the same ``√`` of it, so the two agree bit for bit. It skips
scipy's feature transform and its four grid-sized integer and float arrays, which most of its time went to.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True, nogil=True)
def squared_distances(foreground: NDArray[np.bool_]) -> NDArray[np.int64]:  # pragma: no cover
    """Per cell of a 2-D grid, the squared distance (in cells) to the nearest cell where ``foreground`` is False;
    the grid must hold at least one such cell."""
    nx, ny = foreground.shape
    far = np.int64(1) << 40
    g = np.empty((nx, ny), dtype=np.int64)
    for j in range(ny):  # down each column: the distance to the nearest background cell in it, squared
        run = far
        for i in range(nx):
            if not foreground[i, j]:
                run = 0
            elif run < far:
                run += 1
            g[i, j] = run
        run = far
        for i in range(nx - 1, -1, -1):
            if not foreground[i, j]:
                run = 0
            elif run < far:
                run += 1
            if run < g[i, j]:
                g[i, j] = run
    for i in range(nx):
        for j in range(ny):
            if g[i, j] < far:
                g[i, j] = g[i, j] * g[i, j]
    out = np.empty((nx, ny), dtype=np.int64)
    v = np.empty(ny, dtype=np.int64)
    z = np.empty(ny + 1, dtype=np.float64)
    for i in range(nx):  # along each row: min over j' of g[i, j'] + (j − j')², the lower envelope of parabolas
        k = -1
        for q in range(ny):
            f = g[i, q]
            if f >= far:
                continue
            while True:
                if k < 0:
                    k = 0
                    v[0] = q
                    z[0] = -np.inf
                    z[1] = np.inf
                    break
                p = v[k]
                s = ((f + q * q) - (g[i, p] + p * p)) / (2.0 * (q - p))
                if s <= z[k]:
                    k -= 1
                    continue
                k += 1
                v[k] = q
                z[k] = s
                z[k + 1] = np.inf
                break
        k = 0
        for q in range(ny):
            while z[k + 1] < q:
                k += 1
            p = v[k]
            out[i, q] = (q - p) * (q - p) + g[i, p]
    return out


def distance_transform(foreground: NDArray[np.bool_]) -> NDArray[np.float64]:
    """``scipy.ndimage.distance_transform_edt(foreground)`` of a 2-D grid, bit for bit (scipy's own when the grid
    has no background cell)."""
    grid = np.ascontiguousarray(foreground, dtype=np.bool_)
    if grid.ndim != 2 or grid.all() or grid.size == 0 or max(grid.shape) > 1 << 19:
        from scipy import ndimage

        return ndimage.distance_transform_edt(foreground)
    return np.sqrt(squared_distances(grid).astype(np.float64))
