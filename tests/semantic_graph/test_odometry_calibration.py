"""Calibrated odometry information (issue 18 items 3-4): the consecutive edges' heading sigma scaled by
``pose_graph.odometry_heading_sigma_scale`` reaches the pose graph's odometry factors, PCM's dead-reckoned chain and,
through the closure likelihood, the particle weight with the default (iSAM2) back end."""

from __future__ import annotations

import numpy as np
from drifted_square import REGISTERED, drifted_square, square
from two_room_world import drive, two_rooms

from mapping.config import ParticleConfig, PoseGraphConfig, SemmapConfig
from mapping.filter import robust_backend
from mapping.filter.closure_verification import OdometryChain
from mapping.filter.metric import update_after_closures
from mapping.filter.particle import Particle
from mapping.filter.pose_graph import PoseGraph, calibrated_sigmas, odometry_sigmas
from mapping.geometry import between, compose
from mapping.semantic_graph import SemanticGraphMapper

CLOSURE_SIGMAS = [0.1, 0.1, 0.035]  # a region-edge constraint at the covariance floor
CALIBRATED = SemmapConfig().with_overrides({"pose_graph.odometry_heading_sigma_scale": 3.5})


def test_the_rule_scales_the_heading_sigma_only_and_is_off_by_default() -> None:
    assert PoseGraphConfig().odometry_heading_sigma_scale is None
    assert np.array_equal(calibrated_sigmas(REGISTERED), REGISTERED)
    s = calibrated_sigmas(REGISTERED, config=PoseGraphConfig(odometry_heading_sigma_scale=3.5))
    assert np.allclose(s, [0.012, 0.012, 0.021])
    assert np.array_equal(REGISTERED, [0.012, 0.012, 0.006])  # the caller's sigmas are not changed in place
    assert not robust_backend.applies(SemmapConfig()) and robust_backend.applies(CALIBRATED)


def test_the_pose_graph_odometry_factor_carries_the_calibrated_information() -> None:
    """Given sigmas (a registered edge) and the motion model's alike; an explicit information matrix is kept."""
    g = PoseGraph(config=CALIBRATED.pose_graph)
    g.add_node(0, np.zeros(3))
    g.add_node(1, [0.5, 0.0, 0.0], odometry_from=0, sigmas=REGISTERED)
    g.add_node(2, [1.0, 0.0, 0.1], odometry_from=1)
    g.add_node(3, [1.5, 0.0, 0.1], odometry_from=2, information=np.eye(3))
    odometry = [f for f in g.factors if f.kind == "odometry"]
    assert np.allclose(np.diag(odometry[0].information), 1.0 / np.array([0.012, 0.012, 0.021]) ** 2)
    plain = PoseGraph()
    plain.add_node(0, np.zeros(3))
    plain.add_node(2, [0.5, 0.0, 0.1], odometry_from=0)
    model = np.diag(plain.factors[1].information)
    assert np.allclose(np.diag(odometry[1].information), model / np.array([1.0, 1.0, 3.5**2]))
    assert np.array_equal(odometry[2].information, np.eye(3))


def test_the_dead_reckoned_chain_takes_the_edges_sigmas_when_given() -> None:
    """PCM's chain: with sigmas its covariance is theirs (a straight 1-step chain: the step's own), else the motion
    model's times ``sigma_scale``."""
    given, model = OdometryChain(), OdometryChain(sigma_scale=3.0)
    given.append([0.5, 0.0, 0.0], calibrated_sigmas(REGISTERED, config=CALIBRATED.pose_graph))
    model.append([0.5, 0.0, 0.0])
    assert np.allclose(np.diag(given.relative(0, 1)[1]), [0.012**2, 0.012**2, 0.021**2])
    assert np.allclose(np.diag(model.relative(0, 1)[1]), (3.0 * odometry_sigmas([0.5, 0.0, 0.0])) ** 2)


def _weight_of_round(p: Particle, closures: list[tuple[int, int, np.ndarray]], config: SemmapConfig) -> float:
    """One round as ClosureCheck.verify runs it (constraints, iSAM2, then revise when it applies): the log-weight
    the round's closures add."""
    before = p.log_weight
    for a, b, z in closures:
        p.poses.add_constraint(a, b, z, sigmas=CLOSURE_SIGMAS)
    update_after_closures(p)
    if robust_backend.applies(config):
        robust_backend.revise(p, list(range(len(closures))), config)
    return p.log_weight - before


def test_a_particle_that_accepts_an_inconsistent_closure_loses_weight_on_calibrated_odometry() -> None:
    """With the default back end and calibrated odometry, the true closure back onto the start after a drifted loop
    scores about nothing and a look-alike (the square's top matched onto its bottom, 2 m off) costs near the bound:
    the particle that took the look-alike loses weight against the one that took the true closure. On the
    registered information (the GNC back end's term today) the true closure after drift costs about as much as the
    look-alike, so the weight could not tell them apart: why the term waits for the calibration."""
    truth = square()
    true = [(39, 0, between(truth[39], truth[0]))]
    wrong = [(5, 25, compose(between(truth[5], truth[25]), np.array([2.0, 0.0, 0.0])))]
    bound = CALIBRATED.robust_backend.chi2

    right_w = _weight_of_round(drifted_square(truth, CALIBRATED.pose_graph, 0.006), true, CALIBRATED)
    wrong_w = _weight_of_round(drifted_square(truth, CALIBRATED.pose_graph, 0.006), wrong, CALIBRATED)
    assert right_w > -1.5  # a true closure: χ² about its expectation
    assert wrong_w < -0.6 * (bound - 3) / 2  # the look-alike: near the bound
    assert wrong_w < right_w - 3.0

    # Off (today's default): no term at all; on the registered information the true closure costs as a wrong one.
    assert _weight_of_round(drifted_square(truth, SemmapConfig().pose_graph, 0.006), wrong, SemmapConfig()) == 0.0
    registered = SemmapConfig().with_overrides({"robust_backend.likelihood_scale": 1.0})
    p = drifted_square(truth, registered.pose_graph, 0.006)
    for a, b, z in true:
        p.poses.add_constraint(a, b, z, sigmas=CLOSURE_SIGMAS)
    update_after_closures(p)
    chi2 = p.poses.chi2(len(p.poses.factors) - 1)
    assert chi2 > 0.6 * bound


def test_the_mapper_gives_every_particle_the_calibrated_odometry_on_a_generated_tour() -> None:
    """A short tour through two rooms: each particle's odometry factor k carries the shared registered edge's sigmas
    with the heading sigma × 3.5 (the option reaches the filter's pose graphs, not only a hand-built one)."""
    occ, _ = two_rooms()
    events, _, _ = drive(occ, [(2.0, 2.0), (5.0, 2.0), (5.0, 4.0), (9.0, 3.0)])
    cfg = SemmapConfig(particles=ParticleConfig(count=2, seed=0)).with_overrides(
        {"pose_graph.odometry_heading_sigma_scale": 3.5})
    mapper = SemanticGraphMapper(cfg)
    mapper.run(events)
    store = mapper.evidence.store
    assert len(mapper.nodes) > 5
    for p in mapper.particles:
        odometry = {f.keys[1]: f.information for f in p.poses.factors if f.kind == "odometry"}
        assert sorted(odometry) == list(range(1, len(mapper.nodes)))
        for k, info in odometry.items():
            s = store.odometry_edge(k)[1]
            assert np.allclose(np.diag(info), 1.0 / (s * np.array([1.0, 1.0, 3.5])) ** 2)
