"""The free-space grid's compiled beam cells and vote counts give the per-scan numpy version's, exactly."""

from __future__ import annotations

import numpy as np

from mapping.filter.closure_submaps import _FREE_RES, _hit_miss_counts_numpy, hit_miss_counts
from mapping.filter.free_space_kernel import beam_cells
from mapping.geometry import transform_points


def _submap(rng: np.random.Generator, k: int, n: int) -> tuple[np.ndarray, list[np.ndarray]]:
    rel = np.c_[rng.uniform(-3, 3, k), rng.uniform(-3, 3, k), rng.uniform(-3, 3, k)]
    ang = np.linspace(-np.pi / 2, np.pi / 2, n)
    scans = [np.c_[np.cos(ang), np.sin(ang)] * rng.uniform(0.2, 12.0, (n, 1)) for _ in range(k)]
    return rel, scans


def test_hit_miss_counts_equal_the_per_scan_counts() -> None:
    """Random submaps of 1-24 scans (an empty scan among them), on the free-space grid's own bounds and on a grid
    shifted so that beams leave it (the per-scan fallback, or the same IndexError)."""
    rng = np.random.default_rng(0)
    for case in range(60):
        rel, scans = _submap(rng, int(rng.integers(1, 25)), int(rng.integers(1, 200)))
        if case % 4 == 0 and len(scans) > 1:
            scans[0] = np.zeros((0, 2))
        cloud = np.vstack([transform_points(r, s) for r, s in zip(rel, scans)])
        lo = np.minimum(cloud.min(axis=0), rel[:, :2].min(axis=0)) - 1.0 + (rng.uniform(0, 3) if case % 3 == 0 else 0)
        hi = np.maximum(cloud.max(axis=0), rel[:, :2].max(axis=0)) + 1.0
        shape = tuple(int(v) for v in np.ceil((hi - lo) / _FREE_RES).astype(int) + 1)
        try:
            want = _hit_miss_counts_numpy(rel, scans, lo, shape)
        except IndexError:
            want = None
        if want is None:
            try:
                hit_miss_counts(rel, scans, lo, shape)
            except IndexError:
                continue
            raise AssertionError("the per-scan counts raise IndexError, the compiled ones do not")
        got = hit_miss_counts(rel, scans, lo, shape)
        for g, w in zip(got, want):
            assert g.dtype == w.dtype and g.shape == w.shape and np.array_equal(g, w)


def test_beam_samples_equal_numpys_bit_for_bit() -> None:
    """On a grid of 2⁻⁵² m (one axis at a time, ``ny = 1``) a sample's cell index is its coordinate's every bit, so
    the compiled ``at + unit · step`` must round as numpy's element-wise operations do (no fused multiply-add)."""
    rng = np.random.default_rng(1)
    n = 2000
    steps = _FREE_RES * np.arange(1, 81)
    length = rng.uniform(0.2, 9.0, n)
    cos = np.cos(rng.uniform(-np.pi, np.pi, n))
    res = 2.0**-52
    for axis in (0, 1):
        at = np.zeros((n, 2))
        at[:, axis] = rng.uniform(4.0, 8.0, n)
        unit = np.zeros((n, 2))
        unit[:, axis] = cos
        got = beam_cells(at, unit, length, steps, 0.3, np.zeros(2), res, 1)
        ok = steps[None, :] < (length[:, None] - 0.3)
        xy = at[:, None, :] + unit[:, None, :] * steps[None, :, None]
        cells = np.floor(xy[ok] / res).astype(np.int64)
        assert np.array_equal(got, cells[:, 0] + cells[:, 1])
