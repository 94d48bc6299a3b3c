"""The compiled kernels of the submap verifier give the numpy and scipy computations they replace, bit for bit:
the ambiguity landscape's scores (``take`` and ``mean``) and the longest contradicting run (sparse components)."""

from __future__ import annotations

import numpy as np

from mapping.filter.closure_submaps import _landscape_scores_numpy, _longest_run_sparse, longest_run
from mapping.filter.landscape_kernel import landscape_scores


def test_landscape_scores_equal_take_and_mean_bit_for_bit() -> None:
    """Random fields, 1-9 rotations, 1-41 offsets and 1-300 points (the verifier's 9 x 41 x 41 x 250 among them)."""
    rng = np.random.default_rng(1)
    shapes = [(9, 41, 250)] + [tuple(int(v) for v in rng.integers(1, [10, 42, 301])) for _ in range(40)]
    for nt, no, npts in shapes:
        nx, ny = (int(v) for v in rng.integers(1, 200, 2))
        field = np.exp(-0.5 * (rng.uniform(0.0, 0.5, size=(nx, ny)) / 0.1) ** 2)
        ix = rng.integers(0, nx, size=(nt, no, npts))
        iy = rng.integers(0, ny, size=(nt, no, npts))
        got = landscape_scores(field.reshape(-1), ix, iy, ny)
        want = _landscape_scores_numpy(field, ix, iy)
        assert got.shape == want.shape == (nt, no, no) and got.tobytes() == want.tobytes()


def test_longest_run_equals_the_sparse_components_bit_for_bit() -> None:
    """Random point sets of 0-300 points, sparse to dense (one run, many, isolated points) and duplicates."""
    rng = np.random.default_rng(2)
    for case in range(400):
        n = int(rng.integers(0, 300))
        pts = rng.uniform(-1, 1, size=(n, 2)) * rng.uniform(0.1, 20.0)
        if case % 7 == 0 and n:
            pts = np.vstack([pts, pts[: n // 2]])
        assert longest_run(pts) == _longest_run_sparse(pts)
