"""SE-Sync's Problem 1 objective and g2o's χ²: zero at consistent poses, gauge invariant, hand values."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.filter.pose_graph_objective import g2o_chi2, se_sync_objective
from mapping.geometry import between, compose
from mapping.io.g2o import G2OEdge, G2OGraph


def _graph(poses: dict[int, np.ndarray], pairs: list[tuple[int, int]], info: np.ndarray) -> G2OGraph:
    return G2OGraph(edges=[G2OEdge(i, j, between(poses[i], poses[j]), info) for i, j in pairs])


def test_zero_at_consistent_poses_and_gauge_invariant():
    rng = np.random.default_rng(5)
    poses = {k: np.array([*rng.normal(size=2), rng.uniform(-3, 3)]) for k in range(6)}
    info = np.array([[40.0, 3.0, 1.0], [3.0, 20.0, 0.5], [1.0, 0.5, 90.0]])
    g = _graph(poses, [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 0), (1, 4)], info)
    assert se_sync_objective(g, poses) == pytest.approx(0.0, abs=1e-18)
    assert g2o_chi2(g, poses) == pytest.approx(0.0, abs=1e-18)
    noisy = {k: v + rng.normal(0, 0.05, 3) for k, v in poses.items()}
    moved = {k: compose([3.0, -2.0, 1.1], v) for k, v in noisy.items()}
    assert se_sync_objective(g, noisy) > 0
    assert se_sync_objective(g, moved) == pytest.approx(se_sync_objective(g, noisy), rel=1e-9)
    assert g2o_chi2(g, moved) == pytest.approx(g2o_chi2(g, noisy), rel=1e-9)


def test_hand_computed_single_edge():
    info = np.array([[4.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 9.0]])
    g = G2OGraph(edges=[G2OEdge(0, 1, np.array([1.0, 0.0, 0.0]), info)])
    poses = {0: np.zeros(3), 1: np.array([1.0, 0.5, 0.2])}
    tau = 2.0 / (1 / 4.0 + 1.0)  # 2 / trace(I_tt⁻¹) = 1.6
    kappa = 9.0
    expected = kappa * 4.0 * (1 - np.cos(0.2)) + tau * 0.25
    assert se_sync_objective(g, poses) == pytest.approx(expected, rel=1e-12)
    # g2o: e = (0, 0.5, 0.2) in the measurement's frame.
    assert g2o_chi2(g, poses) == pytest.approx(1.0 * 0.25 + 9.0 * 0.04, rel=1e-12)
