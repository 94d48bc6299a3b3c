"""The consecutive-match guard with the log's odometry noise learned from its strict matches
(``nodes.register_learned_noise``, mapping/filter/odometry_noise.py), on ray-cast scans in a generated room: exact
odometry teaches small sigmas and the guard refuses a relaxed match that slides 0.2 m; noisy odometry teaches large
ones and the guard keeps a relaxed match that corrects it by 0.3 m. The configured motion model does neither."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import NodeConfig, SemmapConfig
from mapping.events import ScanEvent
from mapping.filter.node_store import NodeStore
from mapping.filter.nodes import Node
from mapping.filter.odometry_noise import FLOOR, OdometryNoise
from mapping.geometry import between, compose

_SCAN = ScanEvent(t=0.0, angle_min=0.0, angle_increment=0.01, range_min=0.0, range_max=10.0, ranges=[1.0])
_LAPS = 12  # nodes on the circle before the last, relaxed one
_LEARNED = NodeConfig(register_min_fitness=0.3, register_odometry_chi2=16.3, register_learned_noise="relaxed",
                      register_learned_noise_min=8)
_CONFIGURED = _LEARNED.model_copy(update={"register_learned_noise": "off"})


def _cluttered(points: np.ndarray, rng: np.random.Generator, fraction: float = 0.5) -> np.ndarray:
    """Half the returns cut short (clutter in front of the walls): the match passes only the relaxed verdict."""
    out = points.copy()
    idx = rng.choice(len(out), int(fraction * len(out)), replace=False)
    out[idx] *= rng.uniform(0.3, 0.8, (len(idx), 1))
    return out


def _circle(k: int) -> np.ndarray:
    """Node k's true pose: 45° apart on a 1.4 m circle in the room (1.07 m steps, turning 45° each)."""
    a = np.deg2rad(45.0 * k)
    return np.array([4.2 + 1.4 * np.cos(a), 2.6 + 1.4 * np.sin(a), a + np.pi / 2])


def _tour(room, rng, noise: tuple[float, float], last_scan, last_odom_error, nodes: NodeConfig) -> NodeStore:
    """``_LAPS`` nodes with clean scans, each step's odometry off by N(0, noise) (m per axis, rad), then one node
    whose scan is ``last_scan(truth)`` and whose odometry step is off by ``last_odom_error``."""
    store = NodeStore(SemmapConfig(nodes=nodes))
    odom = _circle(0)
    for k in range(_LAPS + 1):
        truth = _circle(k)
        if k > 0:
            step = between(_circle(k - 1), truth)
            err = np.asarray(last_odom_error) if k == _LAPS else rng.normal(0.0, [noise[0], noise[0], noise[1]])
            odom = compose(odom, step + err)
        pts = last_scan(truth) if k == _LAPS else room.cast(truth, rng=rng)
        store.add_node(Node(id=k, t=float(k), odom=odom, points=pts, scan=_SCAN))
    return store


def test_exact_odometry_teaches_small_sigmas_and_the_guard_refuses_a_slide(room, rng):
    moved = type(room)(room.segments + np.array([0.0, 0.2, 0.0, 0.2]))  # what the last scan sees slid 0.2 m

    def slid(truth):
        return _cluttered(moved.cast(truth, rng=rng), rng)

    learned = _tour(room, rng, (0.0, 0.0), slid, np.zeros(3), _LEARNED)
    configured = _tour(room, rng, (0.0, 0.0), slid, np.zeros(3), _CONFIGURED)
    assert all(learned.edge_source(k) == "match" for k in range(1, _LAPS))
    np.testing.assert_array_less(learned.noise.scale(), 0.25)  # the odometry is far better than the model says
    assert configured.edge_source(_LAPS) == "relaxed"  # under the motion model the slide is within the bound
    truth = between(_circle(_LAPS - 1), _circle(_LAPS))
    assert np.hypot(*(configured.odometry_edge(_LAPS)[0][:2] - truth[:2])) > 0.15
    assert learned.edge_source(_LAPS) == "odometry"  # the learned noise refuses it: the edge is the exact odometry
    np.testing.assert_allclose(learned.odometry_edge(_LAPS)[0], truth, atol=1e-9)


def test_noisy_odometry_teaches_large_sigmas_and_the_guard_keeps_the_correction(room, rng):
    def cluttered(truth):
        return _cluttered(room.cast(truth, rng=rng), rng)

    error = np.array([0.0, 0.3, np.deg2rad(4.0)])  # the last step's odometry: 0.3 m and 4° off
    learned = _tour(room, rng, (0.15, np.deg2rad(5.0)), cluttered, error, _LEARNED)
    configured = _tour(room, rng, (0.15, np.deg2rad(5.0)), cluttered, error, _CONFIGURED)
    assert (learned.noise.scale() > 1.0).all()  # the odometry is worse than the model says
    assert configured.edge_source(_LAPS) == "odometry"  # the motion model refuses the right match
    assert learned.edge_source(_LAPS) == "relaxed"
    truth = between(_circle(_LAPS - 1), _circle(_LAPS))
    assert np.hypot(*(learned.odometry_edge(_LAPS)[0][:2] - truth[:2])) < 0.03


def test_the_estimate_is_the_configured_model_until_enough_matches_then_robust_and_floored():
    noise = OdometryNoise(min_count=3)
    model = np.array([0.05, 0.05, 0.02])
    noise.observe([0.01, 0.0, 0.0], np.zeros(3), model)
    noise.observe([0.02, 0.0, 0.0], np.zeros(3), model)
    assert noise.sigmas(model) is None
    noise.observe([5.0, 0.0, 2 * np.pi], np.zeros(3), model)  # one wild residual (and a wrapped full turn)
    np.testing.assert_allclose(noise.scale(), [1.4826 * 0.02 / 0.05, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(noise.sigmas(model), [1.4826 * 0.02, FLOOR[1], FLOOR[2]])
    assert noise.count == 3
    assert pytest.approx(float(FLOOR[0])) == 0.005


def test_all_also_checks_the_strict_matches_against_the_learned_noise(room, rng):
    # A clean scan of the slid room passes the strict verdict: only "all" checks it, and refuses it.
    moved = type(room)(room.segments + np.array([0.0, 0.2, 0.0, 0.2]))

    def slid(truth):
        return moved.cast(truth, rng=rng)

    relaxed = _tour(room, rng, (0.0, 0.0), slid, np.zeros(3), _LEARNED)
    every = _LEARNED.model_copy(update={"register_learned_noise": "all"})
    checked = _tour(room, rng, (0.0, 0.0), slid, np.zeros(3), every)
    assert relaxed.edge_source(_LAPS) == "match"
    assert checked.edge_source(_LAPS) == "odometry"
    np.testing.assert_allclose(checked.odometry_edge(_LAPS)[0], between(_circle(_LAPS - 1), _circle(_LAPS)), atol=1e-9)
