"""The compiled branch and bound returns what the numpy version returns, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import ScanMatchConfig
from mapping.filter.correlative_kernel import _pairwise_sum
from mapping.filter.scan_matching import correlative_search, prepare_reference
from mapping.geometry import compose


@pytest.mark.parametrize("n", [1, 5, 7, 8, 9, 15, 16, 17, 127, 128, 129, 255, 256, 257, 300, 1000, 5003])
def test_pairwise_sum_is_numpys_sum_bit_for_bit(n):
    """Scores summed in numpy's pairwise order: the same float, not merely a close one."""
    rng = np.random.default_rng(n)
    rows = rng.random((6, n)) ** 3 * 10.0 ** rng.integers(-3, 3, (6, 1))
    expected = rows.sum(axis=-1)
    for row, want in zip(rows, expected):
        assert _pairwise_sum(row, 0, n) == want


def test_pairwise_sum_of_an_inner_slice():
    a = np.random.default_rng(1).random(700)
    assert _pairwise_sum(a, 100, 450) == a[100:550].sum()


@pytest.mark.parametrize("factor", [2, 3, 4, 5])
@pytest.mark.parametrize("case", range(6))
def test_compiled_search_equals_numpy_search(room, factor, case):
    """Random poses, windows, grids and coarse factors (even, odd, the 3-level and 4-level searches)."""
    rng = np.random.default_rng(100 + case)
    a_pose = np.array([rng.uniform(2, 6), rng.uniform(1.5, 4.5), rng.uniform(-np.pi, np.pi)])
    b_pose = compose(a_pose, [rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-0.4, 0.4)])
    a, b = room.cast(a_pose, rng=rng), room.cast(b_pose, rng=rng)
    cfg = ScanMatchConfig(
        search_window_xy=float(rng.choice([0.5, 1.0, 1.5])), search_window_theta_deg=float(rng.choice([6.0, 20.0])),
        search_step_theta_deg=float(rng.choice([1.0, 2.0])), search_resolution=float(rng.choice([0.05, 0.1])),
        search_coarse_factor=factor,
    )
    ref = prepare_reference(a, config=cfg)
    init = compose(np.zeros(3), [rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2)])
    fast = correlative_search(ref, b, initial=init, config=cfg)
    slow = correlative_search(ref, b, initial=init, config=cfg, engine="numpy")
    assert np.array_equal(fast, slow)


def test_compiled_search_off_the_grid_and_with_one_point(room, rng):
    """Points far off the reference's grid score 0 in both versions (border cells), a single point still works."""
    a = room.cast((4.0, 2.5, 0.3), rng=rng)
    ref = prepare_reference(a)
    for cur in (np.array([[40.0, -30.0]]), a[:1] + 0.01, np.vstack([a[:50], [[80.0, 80.0]]])):
        fast = correlative_search(ref, cur, initial=np.zeros(3))
        slow = correlative_search(ref, cur, initial=np.zeros(3), engine="numpy")
        assert np.array_equal(fast, slow)


def test_unknown_engine_is_rejected(room, rng):
    a = room.cast((4.0, 2.5, 0.3), rng=rng)
    with pytest.raises(ValueError, match="engine must be 'compiled' or 'numpy', not 'gpu'"):
        correlative_search(prepare_reference(a), a, initial=np.zeros(3), engine="gpu")
