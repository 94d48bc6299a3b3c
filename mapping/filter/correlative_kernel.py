"""Compiled branch and bound of the correlative search (Olson 2009 §IV), the inner loop of
:func:`mapping.filter.scan_matching.correlative_search`.

The same search as the vectorised numpy version kept beside it (``engine="numpy"``), step for step: the same
blocks opened in the same order (batches of :data:`BATCH`, children sorted by bound with numpy's stable order,
reversed), and every score summed in numpy's pairwise order (:func:`_pairwise_sum`), so the two return the same
pose bit for bit (tested on random fields and on region matches captured from a tour). Compiled with numba
because the numpy version spends most of its time building small arrays between steps: region matches were a
third of the filter's time (docs/semantic-graph.md, speed).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

BATCH = 32  # blocks opened per step (the numpy version's _BATCH)
_BLOCK = 128  # numpy's PW_BLOCKSIZE


@njit(cache=True, nogil=True)
def _block_sum(a: NDArray[np.float64], lo: int, n: int) -> float:  # pragma: no cover - compiled
    """numpy's pairwise sum of at most 128 values: sequential below 8, else 8 accumulators."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    stop = n - n % 8
    while i < stop:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True, nogil=True)
def _pairwise_sum(a: NDArray[np.float64], lo: int, n: int) -> float:  # pragma: no cover - compiled
    """``a[lo:lo + n].sum()`` in numpy's order, bit for bit (see :func:`_pairwise_sum_in`)."""
    return _pairwise_sum_in(a, lo, n, np.empty((64, 3), np.int64), np.empty(64))


@njit(cache=True, nogil=True)
def _pairwise_sum_in(a: NDArray[np.float64], lo: int, n: int, stack: NDArray[np.int64],
                     vals: NDArray[np.float64]) -> float:  # pragma: no cover - compiled
    """``a[lo:lo + n].sum()`` in numpy's order, bit for bit: blocks of at most 128 values, halves (cut at a multiple
    of 8) added pairwise. numpy recurses; this walks the same tree with ``stack`` (rows: first, length, stage) and
    ``vals`` (partial sums), work arrays the caller allocates once (numba's cache cannot hold recursive functions)."""
    if n <= _BLOCK:
        return _block_sum(a, lo, n)
    sp, vp = 0, 0
    stack[0, 0], stack[0, 1], stack[0, 2] = lo, n, 0
    while sp >= 0:
        l, k = stack[sp, 0], stack[sp, 1]
        if k <= _BLOCK:
            vals[vp] = _block_sum(a, l, k)
            vp += 1
            sp -= 1
            continue
        n2 = k // 2
        n2 -= n2 % 8
        stage = stack[sp, 2]
        stack[sp, 2] = stage + 1
        if stage == 0:  # left half first
            sp += 1
            stack[sp, 0], stack[sp, 1], stack[sp, 2] = l, n2, 0
        elif stage == 1:
            sp += 1
            stack[sp, 0], stack[sp, 1], stack[sp, 2] = l + n2, k - n2, 0
        else:  # both halves done: left + right
            vp -= 1
            vals[vp - 1] = vals[vp - 1] + vals[vp]
            sp -= 1
    return vals[0]


@njit(cache=True, nogil=True)
def _score(grid: NDArray[np.float64], ix0: NDArray[np.int64], iy0: NDArray[np.int64], t: int, ox: int, oy: int,
           buf: NDArray[np.float64], stack: NDArray[np.int64], vals: NDArray[np.float64]) -> float:  # pragma: no cover
    """Σ_m grid[clip(ix0[t, m] + ox), clip(iy0[t, m] + oy)]: off-grid cells read from the border; ``buf`` (M,),
    ``stack`` and ``vals`` are work arrays (:func:`_pairwise_sum_in`)."""
    nx, ny = grid.shape
    m = ix0.shape[1]
    for j in range(m):
        i = min(max(ix0[t, j] + ox, 0), nx - 1)
        k = min(max(iy0[t, j] + oy, 0), ny - 1)
        buf[j] = grid[i, k]
    return _pairwise_sum_in(buf, 0, m, stack, vals)


@njit(cache=True, nogil=True)
def _descending(values: NDArray[np.float64]) -> NDArray[np.int64]:  # pragma: no cover - compiled
    """``np.argsort(values, kind="stable")[::-1]``: ties in reverse index order, as the numpy version."""
    return np.argsort(values, kind="mergesort")[::-1]


@njit(cache=True, nogil=True)
def branch_and_bound(
    grids: tuple[NDArray[np.float64], ...],
    sizes: NDArray[np.int64],
    ix0: NDArray[np.int64],
    iy0: NDArray[np.int64],
    starts: NDArray[np.int64],
    half: int,
    n_th: int,
) -> tuple[int, int, int]:  # pragma: no cover - compiled
    """Best (rotation index, x offset, y offset) in fine cells: ``grids[l]`` is the field max-pooled over blocks of
    ``sizes[l]`` (the last, size 1, the fine field); ``ix0, iy0`` ``(n_theta, M)`` the cells of the rotated points at
    the window centre; offsets ``-half … half``. Exhaustive optimum by branch and bound (see the numpy version)."""
    n_t = ix0.shape[0]
    m = ix0.shape[1]
    buf = np.empty(max(m, 1))
    stack = np.empty((64, 3), np.int64)  # work arrays of every score's pairwise sum, allocated once
    vals = np.empty(64)
    nb = starts.shape[0]
    top = np.empty(n_t * nb * nb)
    for t in range(n_t):
        for a in range(nb):
            for b in range(nb):
                top[(t * nb + a) * nb + b] = _score(grids[0], ix0, iy0, t, starts[a], starts[b], buf, stack, vals)
    levels = sizes.shape[0]
    # Per level one list of blocks sorted by bound (at most one per level is open: depth first).
    lt = [np.empty(0, np.int64) for _ in range(levels - 1)]
    lx = [np.empty(0, np.int64) for _ in range(levels - 1)]
    ly = [np.empty(0, np.int64) for _ in range(levels - 1)]
    lb = [np.empty(0, np.float64) for _ in range(levels - 1)]
    pos = np.zeros(levels - 1, np.int64)
    order = _descending(top)
    lt[0] = order // (nb * nb)
    lx[0] = starts[(order // nb) % nb]
    ly[0] = starts[order % nb]
    lb[0] = top[order]
    best_score = -1.0
    best_t, best_x, best_y = n_th, 0, 0
    depth = 0
    while depth >= 0:
        p = pos[depth]
        bb = lb[depth]
        if p >= bb.shape[0] or bb[p] <= best_score:
            depth -= 1
            continue
        end = min(p + BATCH, bb.shape[0])
        pos[depth] = p + BATCH
        size = sizes[depth + 1]
        r = sizes[depth] // size
        grid = grids[depth + 1]
        kept = 0
        for i in range(p, end):
            if bb[i] > best_score:
                kept += 1
        ct = np.empty(kept * r * r, np.int64)
        cx = np.empty(kept * r * r, np.int64)
        cy = np.empty(kept * r * r, np.int64)
        cs = np.empty(kept * r * r)
        c = 0
        for i in range(p, end):
            if not bb[i] > best_score:
                continue
            t = lt[depth][i]
            for a in range(r):
                ox = lx[depth][i] + size * a
                for b in range(r):
                    oy = ly[depth][i] + size * b
                    ct[c], cx[c], cy[c] = t, ox, oy
                    cs[c] = -1.0 if ox > half or oy > half else _score(grid, ix0, iy0, t, ox, oy, buf, stack, vals)
                    c += 1
        if c == 0:
            continue
        if size == 1:  # fine cells: exact scores; the first maximum, as np.argmax
            j = int(np.argmax(cs))
            if cs[j] > best_score:
                best_score, best_t, best_x, best_y = cs[j], ct[j], cx[j], cy[j]
            continue
        nxt = _descending(cs)
        n_keep = 0
        for j in nxt:
            if cs[j] > best_score:
                n_keep += 1
        sel = np.empty(n_keep, np.int64)
        q = 0
        for j in nxt:
            if cs[j] > best_score:
                sel[q] = j
                q += 1
        depth += 1
        lt[depth], lx[depth], ly[depth], lb[depth] = ct[sel], cx[sel], cy[sel], cs[sel]
        pos[depth] = 0
    return best_t, best_x, best_y
