"""Compiled connected components of a point set's close pairs, with each component's bounding box
(:func:`mapping.filter.closure_submaps.longest_run`).

``longest_run`` links the points within a distance of each other (the pairs of ``cKDTree.query_pairs``, kept) and
measures each connected component by the diagonal of its bounding box. It built a sparse matrix and ran scipy's
``connected_components`` on it, thousands of times per tour on a few dozen points, where the matrix's Python-level
construction is most of the cost. Here a union-find over the same pairs gives the same partition (the component
numbering differs, which nothing reads: each component's box is the exact minimum and maximum of its points, and the
longest diagonal is their maximum, in any order).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True, nogil=True)
def component_boxes(points: NDArray[np.float64], pairs: NDArray[np.int64]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:  # pragma: no cover
    """The lower and upper corners ``(k, 2)`` of the bounding boxes of the ``k`` connected components of the graph on
    ``points`` ``(n, 2)`` whose edges are ``pairs`` ``(m, 2)`` (point indices)."""
    n = len(points)
    parent = np.arange(n)
    for e in range(len(pairs)):
        a, b = pairs[e, 0], pairs[e, 1]
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        while parent[b] != b:
            parent[b] = parent[parent[b]]
            b = parent[b]
        if a != b:
            if a < b:
                parent[b] = a
            else:
                parent[a] = b
    label = np.full(n, -1, dtype=np.int64)
    k = 0
    root = np.empty(n, dtype=np.int64)
    for i in range(n):
        r = i
        while parent[r] != r:
            r = parent[r]
        root[i] = r
        if label[r] < 0:
            label[r] = k
            k += 1
    lo = np.full((k, 2), np.inf)
    hi = np.full((k, 2), -np.inf)
    for i in range(n):
        c = label[root[i]]
        for d in range(2):
            v = points[i, d]
            if v < lo[c, d]:
                lo[c, d] = v
            if v > hi[c, d]:
                hi[c, d] = v
    return lo, hi
