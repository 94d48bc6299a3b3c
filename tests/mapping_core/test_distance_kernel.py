"""The compiled exact distance transform gives scipy's ``distance_transform_edt``, bit for bit."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from mapping.filter.distance_kernel import distance_transform


def test_distance_transform_equals_scipys_bit_for_bit() -> None:
    """Random grids of 1-120 cells a side with sparse to dense background, a single background cell, one row or
    column, and a grid with no background at all (scipy's own answer)."""
    rng = np.random.default_rng(0)
    for case in range(300):
        nx, ny = (int(v) for v in rng.integers(1, 120, 2))
        foreground = rng.uniform(size=(nx, ny)) > [0.001, 0.01, 0.1, 0.5, 0.95][case % 5]
        if case % 11 == 0:
            foreground[:] = True
            foreground[rng.integers(nx), rng.integers(ny)] = False
        if case % 13 == 0:
            foreground[:] = True
        got, want = distance_transform(foreground), ndimage.distance_transform_edt(foreground)
        assert got.dtype == want.dtype and got.shape == want.shape and got.tobytes() == want.tobytes()
