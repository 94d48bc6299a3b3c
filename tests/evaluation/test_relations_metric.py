"""Kümmerle et al. 2009 relations metric: exact relations score 0, known perturbations give known errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mapping.errors import InputError
from mapping.evaluation import lookup_poses, read_relations, relations_error, relations_from_trajectory
from mapping.evaluation.relations import relation_errors
from mapping.geometry import between, compose
from mapping.io.tum import Trajectory


def curvy(n: int = 60, rng: np.random.Generator | None = None) -> Trajectory:
    rng = rng or np.random.default_rng(7)
    steps = np.column_stack([rng.uniform(0.1, 0.4, n), rng.normal(0, 0.02, n), rng.normal(0, 0.2, n)])
    poses = [np.array([3.0, -1.0, 0.5])]
    for s in steps[1:]:
        poses.append(compose(poses[-1], s))
    return Trajectory(1000.0 + 0.2 * np.arange(n), np.array(poses))


def test_relations_composed_from_the_trajectory_score_zero() -> None:
    traj = curvy()
    rng = np.random.default_rng(1)
    pairs = np.sort(rng.choice(len(traj), size=(80, 2)), axis=1)
    r = relations_error(traj, relations_from_trajectory(traj, pairs))
    assert (r.used, r.missing, r.interpolated) == (80, 0, 0)
    assert r.translation_m.max < 1e-12 and r.rotation_deg.max < 1e-10


def test_known_perturbation_gives_known_error() -> None:
    traj = curvy()
    pairs = np.array([[i, i + 1] for i in range(0, 58, 2)])
    truth = relations_from_trajectory(traj, pairs)
    # Move every second pose 0.1 m forward and turn it 2 degrees, in its own frame.
    bumped = traj.poses.copy()
    bumped[1::2] = compose(bumped[1::2], np.array([0.1, 0.0, np.radians(2.0)]))
    r = relations_error(Trajectory(traj.t, bumped), truth)
    assert r.used == len(pairs)
    assert r.translation_m.mean == pytest.approx(0.1, abs=1e-12)
    assert r.translation_m.std == pytest.approx(0.0, abs=1e-12)
    assert r.rotation_deg.max == pytest.approx(2.0, abs=1e-9)
    assert r.translation_m.rms == pytest.approx(0.1, abs=1e-12)


def test_error_is_estimate_minus_truth_in_the_relation_frame() -> None:
    # est δ = (1, 0, 0); true δ = (1, 0, pi/2): δ_est ⊖ δ_true = δ_true⁻¹ ⊕ δ_est = (0, 0, -pi/2).
    traj = Trajectory(np.array([0.0, 1.0]), np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    from mapping.evaluation.relations import Relations

    rel = Relations(np.array([0.0]), np.array([1.0]), np.array([[1.0, 0.0, np.pi / 2]]))
    err, used, _ = relation_errors(traj, rel)
    np.testing.assert_allclose(err[0], [0.0, 0.0, -np.pi / 2], atol=1e-12)
    assert used.all()


def test_interpolation_and_missing_relations() -> None:
    # Straight line at 1 m/s with heading 0: SE(2) interpolation is exact here.
    t = np.arange(0.0, 10.0, 0.2)
    traj = Trajectory(t, np.column_stack([t, np.zeros_like(t), np.zeros_like(t)]))
    from mapping.evaluation.relations import Relations

    t1 = np.array([1.0, 2.1, 3.00005, 9.9, 4.0])
    t2 = np.array([2.0, 3.3, 4.0, 10.5, -1.0])
    delta = np.column_stack([t2 - t1, np.zeros(5), np.zeros(5)])
    r = relations_error(traj, Relations(t1, t2, delta))
    # 9.9 is past the last stamp (9.8) and 10.5 beyond it; -1.0 before the first: both missing.
    assert (r.used, r.missing, r.interpolated) == (3, 2, 1)
    assert r.missing_examples == [(9.9, 10.5), (4.0, -1.0)]
    # 3.00005 matched exactly to 3.0 within 1e-4 s, so that relation is off by 5e-5 m.
    assert r.translation_m.max == pytest.approx(5e-5, abs=1e-9)
    # A gap wider than interpolation_gap is not bridged.
    sparse = Trajectory(np.array([0.0, 2.0]), np.array([[0.0, 0, 0], [2.0, 0, 0]]))
    a = lookup_poses(sparse, [1.0], interpolation_gap=0.5)
    assert not a.found[0] and np.isnan(a.poses[0]).all()
    b = lookup_poses(sparse, [1.0], interpolation_gap=2.0)
    assert b.interpolated[0]
    np.testing.assert_allclose(b.poses[0], [1.0, 0.0, 0.0])


def test_read_relations_and_errors(tmp_path: Path) -> None:
    p = tmp_path / "x.relations"
    p.write_text("# t1 t2 x y z roll pitch yaw\n1.5 2.5 0.3 0.1 0.0  0.0 0.0 0.2\n\n")
    rel = read_relations(p)
    assert len(rel) == 1 and rel.t1[0] == 1.5
    np.testing.assert_allclose(rel.delta[0], [0.3, 0.1, 0.2])
    p.write_text("1.5 2.5 0.3 0.1 0.0 0.0 0.0 0.2\n1.5 2.5 0.3 x 0 0 0 0\n")
    with pytest.raises(InputError) as info:
        read_relations(p)
    assert str(info.value) == f"{p}:2: y: not a number: 'x'"
    p.write_text("1.5 2.5 0.3\n")
    with pytest.raises(InputError, match=r":1: y: expected 8 numbers"):
        read_relations(p)


def flaser_odometry(clf: Path) -> Trajectory:
    """Raw odometry of FLASER lines: ``FLASER n r_1..r_n x y theta odom_x odom_y odom_theta ipc_timestamp ...``."""
    ts, poses = [], []
    for line in clf.read_text().splitlines():
        tok = line.split()
        if not tok or tok[0] != "FLASER":
            continue
        o = 2 + int(tok[1])
        poses.append([float(v) for v in tok[o + 3 : o + 6]])
        ts.append(float(tok[o + 6]))
    return Trajectory(np.array(ts), np.array(poses))


@pytest.mark.realdata
def test_mit_csail_raw_odometry_against_relations(shared_data: Path) -> None:
    base = shared_data / "carmen_slam_benchmark"
    odom = flaser_odometry(base / "logs" / "mit-csail.clf")
    rel = read_relations(base / "relations" / "mit-csail.relations")
    assert len(odom) == 1988
    r = relations_error(odom, rel)
    assert (r.relations, r.used, r.missing, r.interpolated) == (1172, 1172, 0, 0)
    assert np.isfinite([r.translation_m.mean, r.translation_m.std, r.rotation_deg.mean]).all()
    # Raw odometry drifts, so it is worse than the published scan-matching baseline (0.106 m) ...
    assert r.translation_m.mean > 0.106
    # ... and SOURCE.md notes 534 relations whose translation equals the raw odometry's to < 1 mm,
    # which holds only if the relation frame convention (pose at t2 in the frame at t1) is right.
    a1 = lookup_poses(odom, rel.t1).poses
    a2 = lookup_poses(odom, rel.t2).poses
    same = np.hypot(*(between(a1, a2)[:, :2] - rel.delta[:, :2]).T) < 1e-3
    assert int(same.sum()) == 534


@settings(max_examples=30, deadline=None)
@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(-np.pi, np.pi), st.integers(0, 2**31 - 1))
def test_relations_error_is_invariant_to_moving_the_whole_estimate(x: float, y: float, th: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    truth = curvy(30, rng)
    pairs = np.sort(rng.choice(30, size=(20, 2)), axis=1)
    rel = relations_from_trajectory(truth, pairs)
    noisy = Trajectory(truth.t, compose(truth.poses, rng.normal(0, [0.05, 0.05, 0.02], size=(30, 3))))
    moved = Trajectory(truth.t, compose(np.array([x, y, th]), noisy.poses))
    a, b = relations_error(noisy, rel), relations_error(moved, rel)
    assert b.translation_m.mean == pytest.approx(a.translation_m.mean, abs=1e-9)
    assert b.rotation_deg.mean == pytest.approx(a.rotation_deg.mean, abs=1e-7)
