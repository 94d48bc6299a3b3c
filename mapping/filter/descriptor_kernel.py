"""Compiled best shift of the Scan Context distance of two binary descriptors
(:func:`mapping.filter.place_recognition._binary_descriptor_distance`).

Per circular shift ``s`` the distance is the sum of ``1 − cos`` over the columns occupied in both descriptors plus
the count of columns occupied in one only, over the count occupied in either; the numpy version takes each shift's
sum with ``(1.0 - cos).sum()`` on the masked columns, 60 small reductions a pair. Here one loop does every shift:
the same element-wise operations (``dots / (na · nb)``, then ``1 − cos``; numba contracts no multiply-add) into a
buffer in column order, summed in numpy's pairwise order (the correlative search's ``_pairwise_sum_in``), so the
distances and the best shift (the first strictly best, as the loop finds it) are the same bits.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from mapping.filter.correlative_kernel import _pairwise_sum_in


@njit(cache=True, nogil=True)
def best_shift(dots: NDArray[np.float64], na: NDArray[np.float64], nbs: NDArray[np.float64]
               ) -> tuple[float, int]:  # pragma: no cover
    """The smallest distance over the shifts (1.0 when none is below it) and its shift: ``dots[s, c]`` the column
    product of ``a``'s column ``c`` and ``b``'s column ``c + s``, ``na[c]`` the norm of ``a``'s column, ``nbs[s, c]``
    that of ``b``'s column ``c + s``; shifts with no column occupied in both are skipped."""
    shifts, cols = dots.shape
    buf = np.empty(cols, dtype=np.float64)
    stack = np.empty((64, 3), np.int64)  # work arrays of the pairwise sums
    vals = np.empty(64)
    best, best_s = 1.0, 0
    for s in range(shifts):
        m = 0
        either = 0
        one_only = 0
        for c in range(cols):
            has_a = na[c] > 0
            has_b = nbs[s, c] > 0
            if has_a and has_b:
                buf[m] = 1.0 - dots[s, c] / (na[c] * nbs[s, c])
                m += 1
            if has_a or has_b:
                either += 1
            if has_a != has_b:
                one_only += 1
        if m == 0:
            continue
        d = (_pairwise_sum_in(buf, 0, m, stack, vals) + float(one_only)) / float(either)
        if d < best:
            best, best_s = d, s
    return best, best_s
