"""Per-particle iSAM2 pose graph: loop closure, copy independence, covariance growth, g2o export."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from mapping.config import PoseGraphConfig
from mapping.filter.pose_graph import PoseGraph, gtsam_factor, odometry_sigmas
from mapping.geometry import between, compose, wrap_angle
from mapping.io.g2o import read_g2o


def _square(rng: np.random.Generator, *, side: int = 5) -> tuple[np.ndarray, list[np.ndarray]]:
    """True poses around a square (1 m steps, 90° turns at corners) and noisy odometry between them."""
    truth = [np.zeros(3)]
    for i in range(4 * side):
        turn = np.pi / 2 if (i + 1) % side == 0 else 0.0
        truth.append(compose(truth[-1], [1.0, 0.0, turn]))
    truth = np.array(truth)
    odo = [compose(between(a, b), rng.normal(0, [0.03, 0.03, 0.03])) for a, b in zip(truth, truth[1:])]
    return truth, odo


def _chain(
    odo: list[np.ndarray], *, config: PoseGraphConfig | None = None, sigmas: list[float] | None = None
) -> PoseGraph:
    g = PoseGraph(config=config)
    pose = np.zeros(3)
    g.add_node(0, pose)
    for k, rel in enumerate(odo, start=1):
        pose = compose(pose, rel)
        g.add_node(k, pose, odometry_from=k - 1, relative=rel, sigmas=sigmas)
        g.update()
    return g


def _ate(g: PoseGraph, truth: np.ndarray) -> float:
    est = g.estimate_array()
    return float(np.sqrt(np.mean(np.sum((est[:, :2] - truth[:, :2]) ** 2, axis=1))))


def test_loop_closure_reduces_error(rng):
    truth, odo = _square(rng)
    g = _chain(odo, sigmas=[0.03, 0.03, 0.03])  # the noise the odometry was drawn with
    before = _ate(g, truth)
    last = len(truth) - 1
    # The robot is back at the start: a scan match says node `last` sits on node 0.
    g.add_constraint(0, last, between(truth[0], truth[last]), sigmas=[0.02, 0.02, 0.01])
    g.update(iterations=3)
    after = _ate(g, truth)
    assert before > 0.1
    assert after < 0.6 * before
    assert np.hypot(*(g.estimate(last)[:2] - truth[last][:2])) < 0.05
    # iSAM2's incremental answer is the batch optimum of the same factors.
    graph = gtsam.NonlinearFactorGraph()
    for rec in g.factors:
        graph.add(gtsam_factor(rec))
    init = gtsam.Values()
    for k, v in g.initial.items():
        init.insert(k, gtsam.Pose2(*v))
    batch = gtsam.LevenbergMarquardtOptimizer(graph, init).optimize()
    for k in g.keys:
        b = batch.atPose2(k)
        assert np.allclose(g.estimate(k), [b.x(), b.y(), b.theta()], atol=1e-3)


def test_copy_is_independent(rng):
    truth, odo = _square(rng)
    parent = _chain(odo)
    last = len(truth) - 1
    before = parent.estimates()
    child = parent.copy()
    child.add_constraint(0, last, np.zeros(3), sigmas=[0.02, 0.02, 0.01])
    child.update(iterations=3)
    moved = np.hypot(*(child.estimate(last)[:2] - before[last][:2]))
    assert moved > 0.1  # the copy really changed...
    after = parent.estimates()
    for k in before:  # ...and the parent did not
        assert np.allclose(after[k], before[k], atol=1e-12)
    assert len(parent.factors) == len(child.factors) - 1
    # The parent keeps working on its own: a different closure moves it elsewhere.
    parent.add_constraint(0, last, [0.5, 0.0, 0.0], sigmas=[0.02, 0.02, 0.01])
    parent.update(iterations=3)
    assert np.hypot(*(parent.estimate(last)[:2] - child.estimate(last)[:2])) > 0.3


def test_rebuild_replays_the_same_solution(rng):
    truth, odo = _square(rng)
    g = _chain(odo)
    g.add_constraint(0, len(truth) - 1, np.zeros(3), sigmas=[0.02, 0.02, 0.01])
    g.update(iterations=5)
    r = PoseGraph.rebuild(g.factors, g.initial)
    r.update(iterations=5)
    assert np.allclose(r.estimate_array(), g.estimate_array(), atol=1e-4)


def test_marginal_covariance_grows_along_chain(rng):
    _, odo = _square(rng)
    g = _chain(odo)
    heading = [g.marginal_covariance(k)[2, 2] for k in range(len(odo) + 1)]
    assert all(b > a for a, b in zip(heading, heading[1:]))
    cov = g.marginal_covariance(3)
    assert np.allclose(cov, cov.T) and np.linalg.eigvalsh(cov)[0] > 0
    # On a straight chain the position uncertainty grows too (around a loop it need not: the lever
    # arm of early heading errors shrinks as the robot comes back).
    line = _chain([np.array([1.0, 0.0, 0.0])] * 10)
    traces = [np.trace(line.marginal_covariance(k)[:2, :2]) for k in range(11)]
    assert all(b > a for a, b in zip(traces, traces[1:]))
    # Cached until the graph changes, then recomputed.
    c10 = line.marginal_covariance(10)
    line.add_constraint(0, 10, [10.0, 0.0, 0.0], sigmas=[0.01, 0.01, 0.01])
    assert np.trace(line.marginal_covariance(10)[:2, :2]) < 0.1 * np.trace(c10[:2, :2])


def test_odometry_sigmas_scale_with_motion_and_have_floors():
    cfg = PoseGraphConfig()
    still = odometry_sigmas([0.0, 0.0, 0.0], config=cfg)
    assert still.tolist() == [cfg.odom_trans_floor, cfg.odom_trans_floor, cfg.odom_rot_floor]
    s1 = odometry_sigmas([1.0, 0.0, 0.0], config=cfg)
    s2 = odometry_sigmas([2.0, 0.0, 0.5], config=cfg)
    assert s1[0] == pytest.approx(cfg.odom_trans_per_m)
    assert s2[0] == pytest.approx(2 * s1[0])
    assert s2[2] == pytest.approx(cfg.odom_rot_per_rad * 0.5 + cfg.odom_rot_per_m * 2.0)


def test_bad_calls_name_the_problem():
    g = PoseGraph()
    g.add_node(0, np.zeros(3))
    with pytest.raises(ValueError, match="already exists"):
        g.add_node(0, np.zeros(3))
    with pytest.raises(ValueError, match="odometry_from"):
        g.add_node(1, np.ones(3))
    with pytest.raises(ValueError, match="node 5 does not exist"):
        g.add_constraint(0, 5, np.zeros(3), sigmas=[1, 1, 1])


def test_to_g2o_round_trip(tmp_path, rng):
    truth, odo = _square(rng)
    g = _chain(odo)
    g.add_constraint(0, len(truth) - 1, np.zeros(3), sigmas=[0.02, 0.02, 0.01])
    path = tmp_path / "graph.g2o"
    g.to_g2o(path)
    back = read_g2o(path)
    est = g.estimates()
    assert sorted(back.vertices) == g.keys
    for k, v in back.vertices.items():
        assert np.array_equal(v, est[k])
    assert back.fixed == [0]
    assert len(back.edges) == len(odo) + 1
    assert np.allclose(back.edges[-1].information, np.diag([2500.0, 2500.0, 10000.0]))
    # Headings in the file are wrapped like gtsam's.
    assert all(abs(wrap_angle(v[2]) - v[2]) < 1e-12 for v in back.vertices.values())


@pytest.mark.realdata
def test_incremental_csail_reaches_the_batch_optimum(shared_data):
    """iSAM2, one vertex at a time on the real CSAIL graph (ill-conditioned information), ends where batch LM does."""
    from mapping.io.g2o import initial_from_odometry
    from mapping.filter.pose_graph import from_g2o
    from mapping.filter.pose_graph_objective import g2o_chi2

    g = read_g2o(shared_data / "pose_graphs_2d" / "se_sync" / "CSAIL.g2o")
    pg = from_g2o(g)
    pg.update(iterations=3)
    fg = gtsam.NonlinearFactorGraph()
    fg.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(0, 0, 0), gtsam.noiseModel.Isotropic.Sigma(3, 1e-6)))
    for e in g.edges:
        fg.add(gtsam.BetweenFactorPose2(e.i, e.j, gtsam.Pose2(*e.measurement), gtsam.noiseModel.Gaussian.Information(e.information)))
    init = gtsam.Values()
    for k, v in initial_from_odometry(g).items():
        init.insert(k, gtsam.Pose2(*v))
    batch = gtsam.LevenbergMarquardtOptimizer(fg, init).optimize()
    best = {k: np.array([batch.atPose2(k).x(), batch.atPose2(k).y(), batch.atPose2(k).theta()]) for k in g.ids()}
    start = g2o_chi2(g, initial_from_odometry(g))
    optimum = g2o_chi2(g, best)
    reached = g2o_chi2(g, pg.estimates())
    assert optimum < 1e-3 * start
    assert reached == pytest.approx(optimum, rel=1e-3)


def test_world_frame_covariance_rotates_with_heading():
    g = PoseGraph()
    g.add_node(0, np.zeros(3))
    # Facing +y after a 90° turn, then driving 5 m: the along-track (body x) uncertainty is world y.
    g.add_node(1, [0.0, 0.0, np.pi / 2], odometry_from=0, sigmas=[0.01, 0.01, 0.001])
    pose = np.array([0.0, 0.0, np.pi / 2])
    for k in range(2, 7):
        pose = compose(pose, [1.0, 0.0, 0.0])
        g.add_node(k, pose, odometry_from=k - 1, sigmas=[0.2, 0.01, 0.001])
    body = g.marginal_covariance(6)
    world = g.marginal_covariance(6, frame="world")
    assert body[0, 0] > 10 * body[1, 1]
    assert world[1, 1] > 10 * world[0, 0]
    assert np.isclose(np.trace(world), np.trace(body))
    est = g.estimates()
    with pytest.raises(ValueError):
        est[6][0] = 1.0  # cached estimates are read-only


def test_relative_covariance_is_that_of_the_chain_between_the_nodes(rng):
    """On a chain the relative uncertainty of nodes a and b comes only from the odometry between them: the
    joint-marginal answer equals the marginal of b in a chain started at a; Σ_a + Σ_b overstates it."""
    _, odo = _square(rng, side=6)
    g = _chain(odo)
    a, b = 9, 15
    sub = PoseGraph()
    pose = g.estimate(a)
    sub.add_node(0, pose)
    for k in range(a, b):
        pose = compose(pose, odo[k])
        sub.add_node(k - a + 1, pose, odometry_from=k - a, relative=odo[k])
        sub.update()
    want = sub.marginal_covariance(b - a, frame="world")
    got = g.relative_covariance(a, b)
    assert np.allclose(got, want, rtol=0.05, atol=1e-6)
    summed = g.marginal_covariance(a, frame="world") + g.marginal_covariance(b, frame="world")
    assert np.trace(got[:2, :2]) < 0.5 * np.trace(summed[:2, :2])
    assert np.allclose(g.relative_covariance(a, a), 0.0)


def test_estimate_array_and_cached_marginals_match_isam(rng):
    """The one-call estimate read (extractPose2) is the per-key estimate in key order, and the marginals kept
    from a joint marginal equal iSAM2's own marginalCovariance."""
    truth, odo = _square(rng)
    g = _chain(odo)
    g.add_constraint(0, len(odo), between(truth[0], truth[-1]), sigmas=[0.05, 0.05, 0.02])
    g.update(iterations=3)
    arr = g.estimate_array()
    assert arr.shape == (len(odo) + 1, 3)
    for k in g.keys:
        pose = g._isam.calculateEstimatePose2(k)
        np.testing.assert_allclose(arr[k], [pose.x(), pose.y(), pose.theta()], atol=1e-12)
    arr[0, 0] = 99.0  # a copy: the graph's cached estimate is untouched
    assert g.estimate_array()[0, 0] != 99.0
    g.relative_covariance(3, 11)
    for k in (3, 11):
        np.testing.assert_allclose(g.marginal_covariance(k), np.asarray(g._isam.marginalCovariance(k)), atol=1e-12)


def test_a_wrong_closure_has_a_large_chi2_and_removing_it_restores_the_graph(rng):
    truth, odo = _square(rng)
    g = _chain(odo, sigmas=[0.03, 0.03, 0.03])
    last = len(truth) - 1
    g.add_constraint(0, last, between(truth[0], truth[last]), sigmas=[0.02, 0.02, 0.01])
    g.update(iterations=3)
    right = len(g.factors) - 1
    before = g.estimate_array().copy()
    # A perceptual-aliasing match: node 10 "is" 3 m beside node 2.
    g.add_constraint(2, 10, [3.0, 0.0, 0.0], sigmas=[0.1, 0.1, 0.035])
    g.update(iterations=3)
    wrong = len(g.factors) - 1
    assert g.chi2(wrong) > 16.3 > g.chi2(right)  # 99.9 % of chi2 with 3 dof
    g.remove(wrong)
    g.update(iterations=3)
    assert len(g.factors) == wrong and g.factors[right].keys == (0, last)
    assert np.allclose(g.estimate_array(), before, atol=1e-3)
    # The removal is kept by a copy, and a later factor still goes in (the slots stay aligned).
    c = g.copy()
    c.add_constraint(0, last, between(truth[0], truth[last]), sigmas=[0.02, 0.02, 0.01])
    c.update()
    c.remove(len(c.factors) - 1)
    c.update()
    assert np.allclose(c.estimate_array(), before, atol=1e-3)
    with pytest.raises(ValueError, match="only scan-match constraints"):
        g.remove(0)


def test_a_buffered_odometry_node_is_solved_at_its_odometry_prediction(rng):
    """Batched odometry (the mapper's default): nodes extending the chain after a loop closure wait in the buffer;
    iSAM2, when handed them in one update, puts each at compose(previous estimate, odometry) as the mapper assumed."""
    truth, odo = _square(rng)
    g = _chain(odo[:-4], sigmas=[0.03, 0.03, 0.03])
    last = len(odo) - 4
    g.add_constraint(0, last, between(truth[0], truth[last]), sigmas=[0.02, 0.02, 0.01])
    g.update(iterations=3)
    predicted = [g.estimate(last)]
    for k, rel in enumerate(odo[-4:], start=last + 1):
        predicted.append(compose(predicted[-1], rel))
        g.add_node(k, predicted[-1], odometry_from=k - 1, relative=rel, sigmas=[0.03, 0.03, 0.03])
    assert g._graph.size() == 4  # still buffered
    solved = g.estimate_array()[last:]
    np.testing.assert_allclose(solved, np.array(predicted), atol=1e-6)


def test_relative_covariances_of_many_pairs_equal_those_asked_one_by_one(rng):
    truth, odo = _square(rng, side=6)
    g = _chain(odo)
    g.add_constraint(0, len(odo), between(truth[0], truth[-1]), sigmas=[0.02, 0.02, 0.01])
    g.update(iterations=3)
    pairs = [(3, 17), (9, 15), (3, 22), (9, 9), (20, 4)]
    alone = [g.copy().relative_covariance(a, b) for a, b in pairs]  # each copy asks iSAM2 for its one pair
    together = g.relative_covariances(pairs)
    for got, want in zip(together, alone, strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-14)
    assert not np.allclose(together[0], together[1])
