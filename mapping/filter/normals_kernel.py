"""Compiled neighbourhood sums of the reference normals (:func:`mapping.filter.scan_matching._normals`).

For each point, the moments of its ``k`` nearest neighbours within ``max_spread`` — their count, the second
moments about their mean — and from them the two eigenvalues of the 2 × 2 scatter matrix and the normal's
validity, the same float operations in the same order as the numpy version kept beside it
(``scan_matching._normals_numpy``): numpy sums a length-``k`` axis one element after the other from +0.0 when
``k < 8`` (its pairwise summation splits runs of 8 and more), and so does this loop, so the two agree bit for bit,
the sign of a zero included (tested on random clouds, some on a 0.1 m lattice, with exact zeros and ties). The principal-axis angle and the normal (``arctan2``, ``sin``, ``cos``) stay in numpy,
whose vectorised transcendental functions need not round as a compiled loop's do. Compiled because the numpy
version spends most of its time in some twenty small array operations per reference: the laser odometry
(``nodes.scan_odometry``) prepares one reference of about 550 points for every registered scan, five per node on
the simulated speed tour.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

MAX_K = 7  # neighbours numpy sums one by one from +0.0; from 8 on its pairwise summation adds in another order


@njit(cache=True, nogil=True)
def neighbourhood_moments(
    pts: NDArray[np.float64], idx: NDArray[np.int64], d: NDArray[np.float64], max_spread: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:  # pragma: no cover
    """Per point ``i`` of the kNN query ``(d, idx)`` (``(n, k)``, ``k ≤ MAX_K``): the scatter moments ``a``
    (xx), ``b`` (xy) and ``cc`` (yy) of its neighbours within ``max_spread`` about their mean, and whether its
    normal is valid (at least 3 such neighbours, a line-like neighbourhood: smaller eigenvalue at most 0.2 of
    the larger, the larger positive)."""
    n, k = idx.shape
    a = np.empty(n)
    b = np.empty(n)
    cc = np.empty(n)
    ok = np.empty(n, dtype=np.bool_)
    w = np.empty(k)
    cx = np.empty(k)
    cy = np.empty(k)
    for i in range(n):
        m = 0
        for j in range(k):
            near = d[i, j] <= max_spread
            w[j] = 1.0 if near else 0.0
            m += near
        # mean = Σ_j nb_j w_j / max(cnt, 1); every sum from +0.0, neighbour by neighbour, as numpy's (the sign of a zero too)
        sx = 0.0
        sy = 0.0
        for j in range(k):
            sx += pts[idx[i, j], 0] * w[j]
            sy += pts[idx[i, j], 1] * w[j]
        den = max(m, 1)
        mx = sx / den
        my = sy / den
        for j in range(k):
            cx[j] = (pts[idx[i, j], 0] - mx) * w[j]
            cy[j] = (pts[idx[i, j], 1] - my) * w[j]
        ta = 0.0
        tb = 0.0
        tc = 0.0
        for j in range(k):
            ta += cx[j] * cx[j]
            tb += cx[j] * cy[j]
            tc += cy[j] * cy[j]
        a[i] = ta
        b[i] = tb
        cc[i] = tc
        half = 0.5 * (ta + tc)
        h = 0.5 * (ta - tc)
        rad = np.sqrt(h * h + tb * tb)
        lmax = half + rad
        lmin = half - rad
        ok[i] = m >= 3 and lmax > 0 and lmin <= 0.2 * max(lmax, 1e-300)
    return a, b, cc, ok
