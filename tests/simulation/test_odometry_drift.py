"""Odometry drifts, but its relative motion stays close to the true motion."""

from __future__ import annotations

import numpy as np

from mapping.config import SimulationConfig
from mapping.geometry import between, wrap_angle
from mapping.simulation.simulator import Tour
from mapping.simulation.trajectory import simulate_odometry


def _odometry(tour: Tour) -> tuple[np.ndarray, np.ndarray]:
    ev = [e for e in tour.events if e.type == "odometry"]
    t = np.array([e.t for e in ev])
    return t, np.array([[e.x, e.y, e.theta] for e in ev])


def test_relative_motion_close_but_drifting(small_tour: Tour, small_config: SimulationConfig) -> None:
    t, odom = _odometry(small_tour)
    true = small_tour.trajectory.at(t)
    assert np.allclose(odom[0], 0.0)
    # Over 2 s windows (about 1.6 m at 0.8 m/s): translation std sqrt(1.6)·0.02 ≈ 0.025 m per axis.
    k = int(round(2.0 * small_config.odom_rate_hz))
    rel_o = between(odom[:-k], odom[k:])
    rel_t = between(true[:-k], true[k:])
    err_xy = np.hypot(*(rel_o[:, :2] - rel_t[:, :2]).T)
    err_th = np.abs(wrap_angle(rel_o[:, 2] - rel_t[:, 2]))
    assert np.percentile(err_xy, 99) < 0.15
    assert np.percentile(err_th, 99) < 0.1
    # ... but the noise is there: relative motion is not exact.
    assert np.median(err_xy) > 1e-3
    # Absolute drift accumulates: the last odometry pose, seen from the start, is off the true one.
    end_true = between(true[0], true[-1])
    drift = np.hypot(*(odom[-1, :2] - end_true[:2]))
    path = np.hypot(*np.diff(true[:, :2], axis=0).T).sum()
    assert 0.005 < drift < 0.2 * path


def test_noise_scales_with_travel_not_rate() -> None:
    """Variance ∝ distance: the same straight metre driven in 10 or 100 steps has the same spread."""
    cfg = SimulationConfig(odom_trans_noise=0.05, odom_rot_noise=0.0, odom_drift_per_m=0.0)
    ends = {}
    for n in (10, 100):
        x = np.linspace(0.0, 1.0, n + 1)
        true = np.column_stack([x, np.zeros_like(x), np.zeros_like(x)])
        rng = np.random.default_rng(n)
        ends[n] = np.array([simulate_odometry(true, config=cfg, rng=rng)[-1, :2] for _ in range(400)])
    for n, e in ends.items():
        # std of the end point per axis is 0.05 m after 1 m (±20 % for 400 samples).
        assert 0.04 < e[:, 0].std() < 0.06, n
        assert 0.04 < e[:, 1].std() < 0.06, n
        assert abs(e[:, 0].mean() - 1.0) < 0.01


def test_turning_in_place_adds_heading_noise_only() -> None:
    cfg = SimulationConfig(odom_rot_noise=0.05)
    th = np.linspace(0.0, np.pi, 50)
    true = np.column_stack([np.zeros_like(th), np.zeros_like(th), th])
    out = simulate_odometry(true, config=cfg, rng=np.random.default_rng(0))
    assert np.allclose(out[:, :2], 0.0)
    # std of the heading error after pi rad: 0.05·sqrt(pi) ≈ 0.089; one draw within 5 sigma.
    assert abs(wrap_angle(out[-1, 2] - np.pi)) < 0.45
