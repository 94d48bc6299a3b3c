"""The closure audit's truth and right/wrong verdicts (benchmarks/mapping/closure_audit.py) on a generated log: a
drifting raw odometry, a "corrected" log of every fourth scan on its own clock, and closures that are right, a
near miss and a look-alike."""

from __future__ import annotations

import numpy as np

from benchmarks.mapping.closure_audit import (
    THRESHOLDS, align, fit_relations, is_right, relative_error, revisit_episodes,
)
from mapping.geometry import between, compose


def _generated_log(n: int = 400, seed: int = 3) -> dict[str, np.ndarray]:
    """A loop driven twice (true poses), odometry with a scale and heading bias (metres off after the loop), unique
    ranges per scan; the corrected log holds every fourth scan, stamped from the log's start."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 4.0 * np.pi, n)
    true = np.stack([5.0 * np.cos(s), 5.0 * np.sin(s), s + np.pi / 2], axis=1)
    steps = between(true[:-1], true[1:])
    odo_steps = steps * np.array([1.03, 1.03, 1.0]) + np.array([0.0, 0.0, 0.01])
    odom = [np.array([10.0, -3.0, 0.4])]
    for d in odo_steps:
        odom.append(compose(odom[-1], d))
    t = 1.0e9 + 0.25 * np.arange(n) + rng.uniform(0.0, 0.01, n)
    ranges = rng.uniform(0.5, 8.0, (n, 90)).round(2)
    k = np.arange(0, n, 4)
    return {"t": t, "true": true, "odom": np.array(odom), "ranges": ranges, "k": k}


def test_truth_follows_the_corrected_poses_not_the_drifting_odometry() -> None:
    g = _generated_log()
    k = g["k"]
    truth, info = align(g["t"], g["ranges"], g["odom"], g["t"][k] - g["t"][0], g["ranges"][k], g["true"][k])
    assert info["matched"] == len(k) and abs(info["offset_s"] - g["t"][0]) < 1e-3
    gt = truth.at(g["t"], g["odom"])
    assert np.abs(gt[:, :2] - g["true"][:, :2]).max() < 0.02  # the raw odometry itself is metres off
    assert np.hypot(*(g["odom"][-1, :2] - compose(g["odom"][0], between(g["true"][0], g["true"][-1]))[:2])) > 1.0

    a, b = 10, 10 + len(g["t"]) // 2  # the same place on the second lap
    true_rel = between(gt[a], gt[b])
    right = compose(true_rel, np.array([0.1, -0.1, np.radians(1.0)]))
    near_miss = compose(true_rel, np.array([0.5, 0.0, np.radians(2.0)]))
    look_alike = compose(true_rel, np.array([4.0, 0.0, 0.0]))  # the next room along
    turned = compose(true_rel, np.array([0.0, 0.0, np.radians(5.0)]))
    assert [is_right(*relative_error(m, true_rel), THRESHOLDS[0]) for m in (right, near_miss, look_alike, turned)] \
        == [True, False, False, False]
    assert [is_right(*relative_error(m, true_rel), THRESHOLDS[1]) for m in (right, near_miss, look_alike, turned)] \
        == [True, True, False, True]
    # The same closure judged against dead reckoning would be called wrong: the truth is what decides.
    odo_rel = between(g["odom"][a], g["odom"][b])
    assert not is_right(*relative_error(right, odo_rel), THRESHOLDS[0])


def test_revisit_episodes_are_the_second_lap() -> None:
    g = _generated_log()
    episodes = revisit_episodes(g["t"], g["true"][:, :2])
    assert len(episodes) == 1
    first, last = episodes[0]
    half = len(g["t"]) // 2
    # The revisit starts 1 m before the first lap closes (within 1 m of the start, 50 s later) and lasts to the end.
    to_start = np.hypot(*(g["true"][:half, :2] - g["true"][0, :2]).T)
    assert first == int(np.flatnonzero((to_start <= 1.0) & (np.arange(half) > half // 2))[0])
    assert last == len(g["t"]) - 1


def test_a_log_of_other_scans_is_refused() -> None:
    g = _generated_log()
    k = g["k"]
    other = np.random.default_rng(9).uniform(0.5, 8.0, (len(k), 90))
    try:
        align(g["t"], g["ranges"], g["odom"], g["t"][k] - g["t"][0], other, g["true"][k])
    except ValueError as e:
        assert "not the same log" in str(e)
    else:
        raise AssertionError("align accepted scans that are not the raw log's")


def test_truth_from_relations_alone_closes_the_loop_the_odometry_misses() -> None:
    """MIT CSAIL has no corrected log: the poses are fitted to its relations. Relations between every fourth scan and
    a few between the two laps (the revisits) recover the true trajectory from metre-off odometry."""
    g = _generated_log()
    t, true = g["t"], g["true"]
    local = np.stack([np.arange(0, len(t) - 4, 4), np.arange(4, len(t), 4)], axis=1)
    half = len(t) // 2
    loops = np.array([[k, k + half] for k in (20, 80, 150)])
    pairs = np.vstack([local, loops])
    delta = between(true[pairs[:, 0]], true[pairs[:, 1]])
    truth, info = fit_relations(t, g["odom"], t[pairs[:, 0]], t[pairs[:, 1]], delta)
    assert info["relations"] == len(pairs) and info["residual_max_m"] < 0.02
    fitted = between(truth.pose[0], truth.pose)
    assert np.hypot(*(fitted[:, :2] - between(true[0], true)[:, :2]).T).max() < 0.1
    odo = between(g["odom"][0], g["odom"])
    assert np.hypot(*(odo[:, :2] - between(true[0], true)[:, :2]).T).max() > 1.0  # the odometry alone is metres off
