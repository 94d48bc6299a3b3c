"""Compiled beam cells and vote counting of a submap's free-space grid
(:func:`mapping.filter.closure_submaps.hit_miss_counts`).

Each scan votes once per cell of the grid: a hit where it has a return, a miss where one of its beams passes and it
has no return. The numpy version kept beside it (``closure_submaps._hit_miss_counts_numpy``) samples every beam at
every step into an array, then finds each scan's cells with ``np.unique`` and ``np.setdiff1d``, two sorts per scan;
here one loop samples only the steps short of the return and marks each cell with the last scan that counted it.
The samples are the same float operations in the same order as numpy's element-wise ones (``at + unit · step``,
then ``floor((x − lo) / res)``; no fused multiply-add: numba leaves float contraction off), so the cells and counts
are the same (tested sample by sample and count by count).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True, nogil=True)
def beam_cells(at: NDArray[np.float64], unit: NDArray[np.float64], length: NDArray[np.float64],
               steps: NDArray[np.float64], gap: float, lo: NDArray[np.float64], res: float, ny: int
               ) -> NDArray[np.int64]:  # pragma: no cover
    """The flat cell index (``floor((at + unit · step − lo) / res)``, row-major with ``ny`` columns) of each beam
    sample: beam ``i`` from ``at[i]`` along ``unit[i]``, at each of ``steps`` below ``length[i] − gap``; beams in
    order, steps in order (numpy's ``xy[ok]``)."""
    n = 0
    for i in range(len(length)):
        limit = length[i] - gap
        for j in range(len(steps)):
            if steps[j] < limit:
                n += 1
    out = np.empty(n, dtype=np.int64)
    k = 0
    for i in range(len(length)):
        limit = length[i] - gap
        for j in range(len(steps)):
            if steps[j] < limit:
                x = at[i, 0] + unit[i, 0] * steps[j]
                y = at[i, 1] + unit[i, 1] * steps[j]
                out[k] = np.int64(math.floor((x - lo[0]) / res)) * ny + np.int64(math.floor((y - lo[1]) / res))
                k += 1
    return out


@njit(cache=True, nogil=True)
def count_votes(
    end_keys: NDArray[np.int64], end_starts: NDArray[np.int64], ray_keys: NDArray[np.int64],
    ray_starts: NDArray[np.int64], cells: int,
) -> tuple[NDArray[np.int32], NDArray[np.int32]]:  # pragma: no cover
    """Per flat cell index in ``[0, cells)``: how many scans have an end point in it (``end_keys[end_starts[s] :
    end_starts[s + 1]]`` are scan ``s``'s) and how many have a beam sample in it (``ray_keys``, likewise) but no end
    point. Every key must lie in ``[0, cells)``."""
    hits = np.zeros(cells, dtype=np.int32)
    misses = np.zeros(cells, dtype=np.int32)
    hit_by = np.full(cells, -1, dtype=np.int64)
    miss_by = np.full(cells, -1, dtype=np.int64)
    for s in range(len(end_starts) - 1):
        for i in range(end_starts[s], end_starts[s + 1]):
            k = end_keys[i]
            if hit_by[k] != s:
                hit_by[k] = s
                hits[k] += 1
        for i in range(ray_starts[s], ray_starts[s + 1]):
            k = ray_keys[i]
            if hit_by[k] != s and miss_by[k] != s:
                miss_by[k] = s
                misses[k] += 1
    return hits, misses
