"""ATE after SE(2) alignment and RPE: rigid copies score 0, known distortions give known errors."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.evaluation import align_se2, trajectory_error
from mapping.evaluation.trajectory_error import rpe_pairs
from mapping.geometry import compose, inverse
from mapping.io.tum import Trajectory, truth_trajectory


def test_align_recovers_a_rigid_transform() -> None:
    rng = np.random.default_rng(0)
    p = rng.normal(size=(30, 2))
    pose = np.array([2.0, -3.0, 0.7])
    q = compose(pose, np.column_stack([p, np.zeros(30)]))[:, :2]
    np.testing.assert_allclose(align_se2(p, q), pose, atol=1e-12)


def test_rigidly_moved_truth_has_zero_ate_and_rpe(truth) -> None:  # type: ignore[no-untyped-def]
    tt = truth_trajectory(truth)
    move = np.array([5.0, 1.0, -2.0])
    est = Trajectory(tt.t, compose(move, tt.poses))
    e = trajectory_error(est, tt)
    assert (e.matched, e.missing) == (len(tt), 0)
    assert e.ate.translation_m.max < 1e-9 and e.ate.rotation_deg.max < 1e-7
    assert e.rpe.translation_m.max < 1e-9 and e.rpe.pairs > 0
    np.testing.assert_allclose(e.ate.alignment, inverse(move), atol=1e-9)


def test_radial_scaling_gives_known_ate() -> None:
    # Corners of a diamond scaled by 1.1 about the centroid: the best alignment is the identity
    # (by symmetry), so every position is off by exactly 0.1 m.
    truth = np.array([[1.0, 0, 0], [0, 1.0, 0], [-1.0, 0, 0], [0, -1.0, 0]])
    est = truth * np.array([1.1, 1.1, 1.0])
    t = np.arange(4.0)
    e = trajectory_error(Trajectory(t, est), Trajectory(t, truth))
    assert e.ate.translation_m.rms == pytest.approx(0.1, abs=1e-12)
    np.testing.assert_allclose(e.ate.alignment, 0.0, atol=1e-12)


def test_scale_drift_gives_known_rpe() -> None:
    # True steps of 0.25 m along x; the estimate's are 10 % long. RPE over 1 m: 0.1 m per pair.
    n = 41
    x = 0.25 * np.arange(n)
    truth = np.column_stack([x, np.zeros(n), np.zeros(n)])
    est = np.column_stack([1.1 * x, np.zeros(n), np.zeros(n)])
    t = 0.5 * np.arange(n)
    e = trajectory_error(Trajectory(t, est), Trajectory(t, truth), delta=1.0, unit="m")
    assert e.rpe.pairs == n - 4
    assert e.rpe.translation_m.mean == pytest.approx(0.1, abs=1e-12)
    assert e.rpe.translation_m.std == pytest.approx(0.0, abs=1e-12)
    e_s = trajectory_error(Trajectory(t, est), Trajectory(t, truth), delta=1.0, unit="s")
    assert e_s.rpe.pairs == n - 2 and e_s.rpe.translation_m.mean == pytest.approx(0.05, abs=1e-12)


def test_rpe_pairs_by_distance() -> None:
    truth = np.array([[0.0, 0, 0], [0.6, 0, 0], [1.0, 0, 0], [1.7, 0, 0], [2.0, 0, 0]])
    pairs = rpe_pairs(np.arange(5.0), truth, delta=1.0, unit="m")
    assert pairs.tolist() == [[0, 2], [1, 3], [2, 4]]


def test_estimate_outside_truth_is_counted_missing() -> None:
    t = np.arange(0.0, 5.0, 0.25)
    truth = Trajectory(t, np.column_stack([t, 0 * t, 0 * t]))
    est = Trajectory(np.append(t, [20.0, 21.0]), np.vstack([truth.poses, [[20.0, 0, 0], [21.0, 0, 0]]]))
    e = trajectory_error(est, truth)
    assert (e.estimated, e.matched, e.missing) == (len(t) + 2, len(t), 2)
    assert e.ate.translation_m.max < 1e-9
    with pytest.raises(ValueError, match="no estimated pose"):
        trajectory_error(Trajectory(np.array([100.0]), np.zeros((1, 3))), truth)


def test_node_pose_residuals_check_the_map_trajectory_contract(truth, make_oracle) -> None:  # type: ignore[no-untyped-def]
    from mapping.evaluation.association import node_pose_residuals

    m = make_oracle(truth)
    traj = truth_trajectory(truth)
    t = [n.t for n in m.nodes]
    poses = np.array([n.pose for n in m.nodes])
    res = node_pose_residuals(traj, t, poses)
    assert np.nanmax(res) < 1e-12 and not np.isnan(res).any()
    poses[3, 0] += 0.25
    res = node_pose_residuals(traj, t, poses)
    assert res[3, 0] == pytest.approx(0.25) and np.delete(res[:, 0], 3).max() < 1e-12
    assert np.isnan(node_pose_residuals(traj, [t[0] + 0.01], poses[:1])).all()
