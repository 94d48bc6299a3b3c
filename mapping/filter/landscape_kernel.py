"""Compiled scoring of the submap verifier's ambiguity landscape (:meth:`mapping.filter.closure_submaps.SubmapVerifier._landscape`).

The landscape scores the current submap's probe points at every pose of a grid of rotations and translations: the
mean likelihood-field value of the points, each at its cell. The numpy version kept beside it
(``closure_submaps._landscape_scores_numpy``) gathers the values of one rotation's 41 x 41 translations x 250 points
into one array with ``np.take`` and takes ``mean(axis=-1)``; here one loop gathers each pose's values into a buffer
and sums them in numpy's own pairwise order (the correlative search's ``_pairwise_sum_in``), so the scores are
the same bits (``mean`` divides that sum by the count). The cell indices are computed by numpy as before and passed in.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from mapping.filter.correlative_kernel import _pairwise_sum_in


@njit(cache=True, nogil=True)
def landscape_scores(flat: NDArray[np.float64], ix: NDArray[np.int64], iy: NDArray[np.int64], ny: int
                     ) -> NDArray[np.float64]:  # pragma: no cover
    """``scores[t, a, b]``: the mean of ``flat[ix[t, a, p] * ny + iy[t, b, p]]`` over the points ``p``, summed in
    numpy's pairwise order (``np.take(...).mean(axis=-1)``, bit for bit). ``ix``, ``iy``: ``(T, O, P)`` cell rows
    and columns of each rotation's points at each translation offset."""
    nt, no, npts = ix.shape
    out = np.empty((nt, no, no), dtype=np.float64)
    buf = np.empty(npts, dtype=np.float64)
    rows = np.empty(npts, dtype=np.int64)  # the flat index of each point's row, once per rotation and x offset
    stack = np.empty((64, 3), np.int64)  # work arrays of every mean's pairwise sum, allocated once
    vals = np.empty(64)
    for t in range(nt):
        for a in range(no):
            for p in range(npts):
                rows[p] = ix[t, a, p] * ny
            for b in range(no):
                for p in range(npts):
                    buf[p] = flat[rows[p] + iy[t, b, p]]
                out[t, a, b] = _pairwise_sum_in(buf, 0, npts, stack, vals) / npts
    return out
