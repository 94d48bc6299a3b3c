"""The robust back end (issue 18 items 3-4): a wrong closure is rejected by graduated non-convexity, leaves the
particle's pose graph and topology, and costs the particle weight; the map is not bent."""

from __future__ import annotations

import math

import numpy as np
import pytest
from drifted_square import drifted_square, square
from loop_worlds import TWIN_B, drift, ring_corridor, twin_path, twin_room_regions, twin_rooms
from two_room_world import drive

from mapping.config import ParticleConfig, RobustBackendConfig, SemanticsConfig, SemmapConfig
from mapping.filter import robust_backend
from mapping.filter.metric import update_after_closures
from mapping.filter.particle import Particle
from mapping.filter.pose_graph import PoseGraph
from mapping.filter.topology import Topology
from mapping.geometry import between, compose
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantics.builtin import semantic_layer_factory
from mapping.trace import ClosuresRevised, EventLog

CONFIG = SemmapConfig(robust_backend=RobustBackendConfig(method="gnc"))
SIGMAS = [0.1, 0.1, 0.035]  # a region-edge constraint at the covariance floor
TRUE_CLOSURES = ((39, 0), (38, 1), (11, 9), (21, 19), (31, 29))  # across the square's corners


def _particle(truth: list[np.ndarray]) -> Particle:
    """The square on odometry (the default motion model), in four regions of ten nodes."""
    topo, poses = Topology(), PoseGraph(config=CONFIG.pose_graph)
    for k, pose in enumerate(truth):
        topo.add_node(k, topo.new_region() if k % 10 == 0 else None)
        poses.add_node(k, pose, odometry_from=k - 1 if k else None)
    poses.update()
    semantics = semantic_layer_factory(SemanticsConfig(layer="uniform"))()
    p = Particle(id=0, topology=topo, poses=poses, semantics=semantics)
    p.est = poses.estimate_array()
    return p


def _round(
    p: Particle, closures: list[tuple[int, int, np.ndarray]], *, robust: bool, config: SemmapConfig = CONFIG
) -> list[int]:
    """One proposal round as ClosureCheck.verify runs it: constraints added, iSAM2 re-solved, the robust check;
    the kept closures' region edges enter the topology. Returns the indices of the kept closures."""
    for a, b, z in closures:
        p.poses.add_constraint(a, b, z, sigmas=SIGMAS)
    update_after_closures(p)
    kept = robust_backend.revise(p, list(range(len(closures))), config) if robust else list(range(len(closures)))
    region = p.topology.region_of
    for k in kept:
        p.topology.accept_edge(region[closures[k][0]], region[closures[k][1]])
    return kept


def _bend(p: Particle, truth: list[np.ndarray]) -> float:
    """How far node 25 sits from where it is relative to node 5 in truth (m)."""
    return float(np.hypot(*(between(p.est[5], p.est[25]) - between(truth[5], truth[25]))[:2]))


MODEL = SemmapConfig(robust_backend=RobustBackendConfig(method="gnc", odometry_sigma_scale=1.0))


@pytest.mark.parametrize("config", [CONFIG, MODEL], ids=["own-odometry", "motion-model"])
def test_one_wrong_closure_is_rejected_and_does_not_bend_the_map(config: SemmapConfig) -> None:
    """Node 25 (the square's top) wrongly matched onto node 5 (its bottom), 2 m off: alone it is absorbed by
    the odometry, but once the true closures across the corners make the square rigid it contradicts them. The
    robust solve rejects it, its region edge leaves the topology, and the particle pays for it (with the GNC
    solve's odometry on the motion model's sigmas as well)."""
    truth = square()
    wrong = (5, 25, compose(between(truth[5], truth[25]), np.array([2.0, 0.0, 0.0])))
    right = [(a, b, between(truth[a], truth[b])) for a, b in TRUE_CLOSURES]
    region = _particle(truth).topology.region_of
    wrong_edge = (region[5], region[25])

    bent = _particle(truth)  # iSAM2 with the Huber kernel only: the trap
    _round(bent, [wrong], robust=False)
    _round(bent, right, robust=False)
    assert _bend(bent, truth) > 0.5 and wrong_edge in bent.topology.accepted

    p = _particle(truth)
    assert _round(p, [wrong], robust=True, config=config) == [0]  # a lone closure has nothing to disagree with
    assert wrong_edge in p.topology.accepted
    before = p.log_weight
    assert _round(p, right, robust=True, config=config) == list(range(len(right)))  # the true closures stay
    assert [f.keys for f in p.poses.factors if f.kind == "constraint"] == [(a, b) for a, b, _ in right]
    assert wrong_edge not in p.topology.accepted and p.closures_refuted == 1
    assert _bend(p, truth) < 0.1

    clean = _particle(truth)  # the same closures without the wrong one
    _round(clean, right, robust=True, config=config)
    assert np.allclose(p.est, clean.est, atol=0.05)
    # The closure likelihood: the rejected closure costs its bound, the fitting ones about nothing.
    assert p.log_weight - before < clean.log_weight - 0.8 * (CONFIG.robust_backend.chi2 - 3) / 2


def test_a_true_closure_after_drift_is_kept_when_the_solve_uses_the_motion_model() -> None:
    """The square's registered odometry turns 0.012 rad too much per metre (0.47 rad over the loop, the return
    2.9 m off); its edges' scan-match sigmas (6 mrad a step) say the chain is good to 0.04 rad. The true closures
    back onto the start then cost more than the bound whatever the solve does, so GNC on the pose graph's own
    odometry rejects them and the loop stays open. On the motion model's sigmas the drift is within the
    model: GNC keeps them, and iSAM2 pulls the loop in."""
    truth = square()
    closures = [(39, 0, between(truth[39], truth[0])), (38, 1, between(truth[38], truth[1]))]
    odometry = drifted_square(truth, CONFIG.pose_graph, 0.012).est
    assert np.hypot(*(between(odometry[0], odometry[39]) - between(truth[0], truth[39]))[:2]) > 2.5

    own = drifted_square(truth, CONFIG.pose_graph, 0.012)
    assert _round(own, closures, robust=True, config=CONFIG) == []
    assert own.closures_refuted == 2 and not any(f.kind == "constraint" for f in own.poses.factors)

    model = drifted_square(truth, CONFIG.pose_graph, 0.012)
    assert _round(model, closures, robust=True, config=MODEL) == [0, 1]
    assert model.closures_refuted == 0
    def gap(est: np.ndarray) -> float:
        return float(np.hypot(*(between(est[39], est[0]) - between(truth[39], truth[0]))[:2]))

    # iSAM2 keeps the registered information and the closures' Huber kernel: the loop is pulled in, not fully shut.
    assert gap(model.est) < 0.5 * gap(own.est)


def test_the_backend_is_off_by_default() -> None:
    assert RobustBackendConfig().method == "none"
    assert RobustBackendConfig().odometry_sigma_scale is None


@pytest.fixture(scope="module")
def twin_tour():
    return drive(twin_rooms(), twin_path())


def test_a_look_alike_closure_from_place_recognition_is_rejected_by_the_robust_solve(twin_tour) -> None:
    """Two identical rooms at the ends of a 30 m corridor: place recognition alone joins them in every particle;
    the robust back end (without the pairwise verification) rejects the join, the rooms stay 30 m apart, and
    no region merge joins them (the corridor's pieces may merge at the end, merge.uniform_hall)."""
    events, t, truth = twin_tour

    log = EventLog()

    def run(backend: str) -> tuple[SemanticGraphMapper, np.ndarray]:
        options = {"place_recognition.enabled": True, "robust_backend.method": backend}
        mapper = SemanticGraphMapper(SemmapConfig(particles=ParticleConfig(count=3, seed=0)).with_overrides(options),
                                     observers=[log] if backend == "gnc" else [])
        mapper.run(events)
        return mapper, truth[np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)]

    def joins(mapper: SemanticGraphMapper, at: np.ndarray) -> list[bool]:
        in_a, in_b = at[:, 0] < 6.5, at[:, 0] > TWIN_B
        return [any((in_a[a] and in_b[b]) or (in_b[a] and in_a[b])
                    for f in p.poses.factors if f.kind == "constraint" for a, b in [f.keys])
                for p in mapper.particles]  # fmt: skip

    naive, at = run("none")
    assert all(joins(naive, at)), "the world must be a trap: place recognition joins A and B"
    mapper, at = run("gnc")
    assert not any(joins(mapper, at))
    first_b = int(np.flatnonzero(at[:, 0] > TWIN_B)[0])
    twin = int(np.argmin(np.hypot(*(at[:first_b, :2] - (at[first_b, :2] - [TWIN_B, 0.0])).T)))
    # The observers hear of each robust solve and of the closures it rejects: the join is among them.
    rejected = [c for e in log.events if isinstance(e, ClosuresRevised) for c in e.rejected]
    side = np.where(at[:, 0] < 6.5, -1, np.where(at[:, 0] > TWIN_B, 1, 0))  # room A, the corridor, room B
    assert any(side[c.a] * side[c.b] == -1 for c in rejected)
    for p in mapper.particles:
        assert p.closures_refuted > 0
        rooms_a, rooms_b = twin_room_regions(p.topology.region_of, at)
        assert rooms_a and rooms_b and not rooms_a & rooms_b, (rooms_a, rooms_b)
        assert abs(np.hypot(*(p.est[first_b, :2] - p.est[twin, :2])) - TWIN_B) < 0.1 * TWIN_B


RING_PATH = [(4.0, 1.5), (1.5, 1.5), (1.5, 13.5), (19.5, 13.5), (19.5, 1.5), (1.5, 1.5), (1.5, 6.0)]


def test_a_drifted_loop_is_closed_by_the_covariance_grown_search() -> None:
    """64 m around a ring corridor on odometry turning 0.01 rad too much per metre and 2 % long (the return is
    5.6 m and 0.66 rad off the start): the fixed 4 m window does not close it; the search window grown with the
    pose graph's marginal covariance does, and the robust solve keeps the closure."""
    events, t, truth = drive(ring_corridor(), RING_PATH)
    events = drift(events, turn_per_m=0.010, scale=1.02)

    def run(**options: object) -> tuple[SemanticGraphMapper, np.ndarray]:
        cfg = SemmapConfig(particles=ParticleConfig(count=3, seed=1))  # odometry between nodes: the drift stays in
        mapper = SemanticGraphMapper(cfg.with_overrides({"nodes.register_consecutive": False, **options}))
        mapper.run(events)
        return mapper, truth[np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)]

    def closed(mapper: SemanticGraphMapper, at: np.ndarray) -> tuple[bool, float, float]:
        last = len(mapper.nodes) - 1
        p = mapper.ml_particle()
        joined = any(f.kind == "constraint" and min(f.keys) < 8 and max(f.keys) > last - 8 for f in p.poses.factors)
        err = between(p.est[0], p.est[last]) - between(at[0], at[last])
        return joined, float(np.hypot(*err[:2])), abs(math.atan2(math.sin(err[2]), math.cos(err[2])))

    fixed, at = run()
    odometry = np.array([n.odom for n in fixed.nodes])
    drifted = between(odometry[0], odometry[-1]) - between(at[0], at[-1])
    assert np.hypot(*drifted[:2]) > 5.0 and abs(drifted[2]) > 0.6  # the drift is large
    assert closed(fixed, at)[1] > 2.0, "the world must be a trap: the fixed window leaves the loop open"
    grown, at = run(**{"search_window.grow_xy_max": 12.0, "robust_backend.method": "gnc"})
    joined, err_xy, err_th = closed(grown, at)
    assert joined and err_xy < 0.5 and err_th < 0.15
