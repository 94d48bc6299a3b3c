"""Spectral normalised-cut bisection (Shi & Malik) and eq. 6 of ICRA 2014."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from mapping.filter.laser_overlap import overlap_similarity
from mapping.filter.regions import bisect, bisection_probability, ncut_value


def _tour(layout, rng, xy):
    poses = []
    for i, (x, y) in enumerate(xy):
        nx, ny = xy[i + 1] if i + 1 < len(xy) else (x + 1.0, y)
        poses.append([x, y, math.atan2(ny - y, nx - x)])
    poses = np.array(poses)
    return poses, [layout.cast(p, rng=rng) for p in poses]


# Through room A, the door at x = 6 (y 0.4..1.3), room B.
_PATH = [(1, 2.5), (2, 2.5), (3, 2.5), (4, 2.5), (5, 0.85), (6, 0.85), (7, 0.85), (8, 2.5), (9, 2.5), (10, 2.5), (11, 2.5)]


def test_two_rooms_split_at_the_door(two_rooms, rng):
    poses, pts = _tour(two_rooms, rng, _PATH)
    s = overlap_similarity(pts, poses, radius=0.1)
    b = bisect(s)
    x = poses[:, 0]
    # Every node inside room A (x < 5.5) on one side, every node inside room B (x > 6.5) on the other.
    assert b.labels[-1]
    assert not b.labels[x < 5.5].any() and b.labels[x > 6.5].all()
    # A clean split has a small Ncut; a split through one room has a large one.
    one_room = bisect(s[:4, :4])
    assert b.ncut < 0.5
    assert one_room.ncut > 2.0 * b.ncut
    assert bisection_probability(b.ncut, alpha=50.0) > 5 * bisection_probability(one_room.ncut, alpha=50.0)


def test_sweep_finds_the_optimal_cut_on_small_graphs():
    rng = np.random.default_rng(7)
    for _ in range(20):
        k = 7
        w = rng.uniform(0.0, 1.0, (k, k))
        w[:3, 3:] *= 0.1
        w[3:, :3] *= 0.1
        w = 0.5 * (w + w.T)
        b = bisect(w)
        best = min(
            ncut_value(w, np.array(lab, dtype=bool))
            for lab in itertools.product([False, True], repeat=k)
            if 0 < sum(lab) < k
        )
        assert b.ncut == pytest.approx(ncut_value(w, b.labels))
        assert b.ncut <= best * 1.05  # the spectral relaxation finds the optimum on such clear cases


def test_disconnected_components_cut_at_zero():
    w = np.zeros((5, 5))
    w[:2, :2] = 1.0
    w[2:, 2:] = 0.5
    b = bisect(w)
    assert b.ncut == 0.0
    assert b.labels.tolist() == [False, False, True, True, True]


def test_degenerate_inputs():
    assert bisect(np.ones((1, 1))).ncut == math.inf
    assert bisect(np.zeros((0, 0))).labels.shape == (0,)
    two = bisect(np.array([[1.0, 0.3], [0.3, 1.0]]))
    assert two.labels.tolist() == [False, True] and two.ncut == pytest.approx(2.0)
    uniform = bisect(np.ones((6, 6)))
    assert uniform.labels.sum() in (1, 2, 3, 4, 5) and uniform.ncut >= 1.0
    with pytest.raises(ValueError, match="similarity"):
        bisect(np.array([[1.0, np.nan], [np.nan, 1.0]]))
    with pytest.raises(ValueError, match="square"):
        bisect(np.ones((2, 3)))


def test_eq6_values():
    assert bisection_probability(0.0, alpha=50.0) == 1.0
    assert bisection_probability(1.0, alpha=50.0) == pytest.approx(1.0 / 51.0)
    assert bisection_probability(0.5, alpha=8.0) == pytest.approx(0.5)
    assert bisection_probability(math.inf, alpha=50.0) == 0.0
    p = [bisection_probability(n, alpha=50.0) for n in np.linspace(0, 2, 21)]
    assert all(a > b for a, b in zip(p, p[1:]))
    with pytest.raises(ValueError, match="ncut"):
        bisection_probability(-0.1, alpha=1.0)


def test_component_of_last_node_matches_connected_components():
    from scipy.sparse.csgraph import connected_components

    from mapping.filter.regions import _component_of_last

    rng = np.random.default_rng(3)
    for _ in range(300):
        k = int(rng.integers(1, 30))
        adj = rng.random((k, k)) < rng.random() * 0.3
        adj = adj | adj.T
        _, comp = connected_components(adj, directed=False)
        np.testing.assert_array_equal(_component_of_last(adj), comp == comp[-1])
