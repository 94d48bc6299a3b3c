"""The compiled neighbourhood sums give the reference normals numpy gives, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from mapping.filter.scan_matching import _normals, _normals_numpy


@pytest.mark.parametrize("k", [3, 4, 5, 6, 7, 8, 11])
@pytest.mark.parametrize("lattice", [False, True])
def test_normals_equal_numpys_bit_for_bit(k: int, lattice: bool) -> None:
    """Random clouds, and clouds on a 0.1 m lattice (axis-aligned lines, ties, exact zeros: the sign of a zero
    decides the angle there); k = 8 and 11 take the numpy path (its pairwise summation)."""
    rng = np.random.default_rng(10 * k + lattice)
    for n in (3, 4, 40, 600):
        pts = rng.normal(0.0, rng.uniform(0.1, 4.0), (n, 2))
        if lattice:
            pts = np.round(pts, 1)
        tree = cKDTree(pts)
        normals, ok = _normals(pts, tree, k=k, max_spread=0.5)
        want_normals, want_ok = _normals_numpy(pts, tree, k=k, max_spread=0.5)
        assert normals.tobytes() == want_normals.tobytes()
        assert np.array_equal(ok, want_ok)
