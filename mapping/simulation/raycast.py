"""Exact grid ray casting, vectorised over many rays at once.

Each ray's cell boundary crossings (Amanatides & Woo traversal) are computed in closed form for all
rays together, sorted, and the first crossing that enters an occupied cell gives the range. No fixed
step, so thin (one pixel) walls and grazing rays are never skipped.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Rays per vectorised block: bounds memory at about ``block · 2·range_max/res · 8`` bytes per array.
_BLOCK = 1024
#: Ranges (m) of the cheap first passes; each pass re-casts only the previous one's misses.
_STAGES = (2.0, 6.0)


def cast_rays(
    occupied: NDArray[np.bool_],
    resolution: float,
    origins: ArrayLike,
    angles: ArrayLike,
    *,
    max_range: float,
) -> NDArray[np.float64]:
    """Range (m) from each origin ``(N, 2)`` along each world angle ``(N,)`` to the first occupied cell.

    ``inf`` when nothing is hit within ``max_range`` (cells outside the grid count as free). An origin
    inside an occupied cell gives 0.
    """
    origins = np.asarray(origins, dtype=float).reshape(-1, 2)
    angles = np.asarray(angles, dtype=float).ravel()
    if origins.shape[0] == 1 and angles.size > 1:
        origins = np.broadcast_to(origins, (angles.size, 2))
    if origins.shape[0] != angles.size:
        raise ValueError(f"{origins.shape[0]} origins for {angles.size} angles")
    out = np.empty(angles.size)
    for s in range(0, angles.size, _BLOCK):
        e = min(s + _BLOCK, angles.size)
        # Indoors most beams hit within a few metres: cast short first, then only the misses further.
        idx = np.arange(s, e)
        r = np.full(e - s, np.inf)
        for reach in (*(x for x in _STAGES if x < max_range), max_range):
            r[idx - s] = _cast_block(occupied, resolution, origins[idx], angles[idx], reach)
            idx = idx[~np.isfinite(r[idx - s])]
            if idx.size == 0:
                break
        out[s:e] = r
    return out


def _first_hit_on_axis(
    occupied: NDArray[np.bool_],
    u0: NDArray[np.float64],
    v0: NDArray[np.float64],
    du: NDArray[np.float64],
    dv: NDArray[np.float64],
    n: int,
    t_max: float,
    *,
    u_is_col: bool,
) -> NDArray[np.float64]:
    """Smallest ray parameter (cells) at which a crossing of the u grid lines enters an occupied cell.

    The ray crosses u lines at ``t_k``; the cell it enters there has u index ``b_k`` (``b_k − 1``
    going backwards) and v index ``floor(v0 + t_k·dv)``. Every cell a ray enters is entered through
    a u line or a v line, so the earlier of the two axes' first hits is the exact traversal hit.
    """
    h, w = occupied.shape
    k = np.arange(n, dtype=float)
    fu = np.floor(u0)[:, None]
    fwd = du[:, None] > 0
    bound = np.where(fwd, fu + 1.0 + k, fu - k)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = (bound - u0[:, None]) / du[:, None]
    t[du == 0.0] = np.inf
    cell_u = (bound - np.where(fwd, 0.0, 1.0)).astype(np.intp)
    t = np.minimum(t, t_max + 1.0)  # beyond reach anyway; keeps the cell arithmetic finite
    cell_v = np.floor(v0[:, None] + t * dv[:, None]).astype(np.intp)
    rows, cols = (cell_v, cell_u) if u_is_col else (cell_u, cell_v)
    inside = (t <= t_max) & (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    hit = np.zeros(t.shape, dtype=bool)
    hit[inside] = occupied[rows[inside], cols[inside]]
    first = np.argmax(hit, axis=1)
    return np.where(hit.any(axis=1), t[np.arange(t.shape[0]), first], np.inf)


def _cast_block(
    occupied: NDArray[np.bool_],
    res: float,
    origins: NDArray[np.float64],
    angles: NDArray[np.float64],
    max_range: float,
) -> NDArray[np.float64]:
    h, w = occupied.shape
    # Grid coordinates: u along columns (x), v along rows (downward, so y flips).
    u0 = origins[:, 0] / res
    v0 = h - origins[:, 1] / res
    du = np.cos(angles)
    dv = -np.sin(angles)
    t_max = max_range / res
    n = int(np.ceil(t_max)) + 1
    t_col = _first_hit_on_axis(occupied, u0, v0, du, dv, n, t_max, u_is_col=True)
    t_row = _first_hit_on_axis(occupied, v0, u0, dv, du, n, t_max, u_is_col=False)
    t = np.minimum(t_col, t_row)
    r0, c0 = np.floor(v0).astype(np.intp), np.floor(u0).astype(np.intp)
    inside = (r0 >= 0) & (r0 < h) & (c0 >= 0) & (c0 < w)
    start_hit = np.zeros(angles.size, dtype=bool)
    start_hit[inside] = occupied[r0[inside], c0[inside]]
    t[start_hit] = 0.0
    return t * res
