"""Place recognition and closure verification (issue 18): look-alikes are refused, drifted loops are closed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from loop_worlds import TWIN_B, drift, ring_corridor, twin_path, twin_room_regions, twin_rooms
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.closure_submaps import SubmapVerifier
from mapping.filter.closure_verification import Closure, ClosureVerifier, OdometryChain, compose_with_covariance
from mapping.filter.place_recognition import descriptor_distance, ring_key, scan_context
from mapping.filter.pose_graph import odometry_sigmas
from mapping.geometry import between, compose, log_map, transform_points
from mapping.semantic_graph import SemanticGraphMapper

VERIFIED = {"place_recognition.enabled": True, "closures.pcm_chi2": 16.3}


def _room_points(rng: np.random.Generator) -> np.ndarray:
    """Walls of an irregular room seen from inside, with clutter, as (N, 2) points."""
    corners = np.array([[-3.0, -2.0], [4.0, -2.0], [4.0, 1.5], [1.0, 3.0], [-3.0, 3.0]])
    walls = [np.linspace(a, b, 80) for a, b in zip(corners, np.roll(corners, -1, axis=0))]
    clutter = rng.uniform(-2.5, 2.5, size=(30, 2))
    return np.vstack([*walls, clutter])


def test_scan_context_is_rotation_invariant_and_recovers_the_heading() -> None:
    pts = _room_points(np.random.default_rng(0))
    desc = scan_context(pts)
    for turn_deg in (36.0, -90.0, 40.0):  # whole sectors (6 deg) and one between them
        turn = math.radians(turn_deg)
        # The same place seen by a robot turned by `turn`: its points are the room's, rotated by -turn.
        seen = transform_points(np.array([0.0, 0.0, -turn]), pts)
        other = scan_context(seen)
        assert np.abs(ring_key(other) - ring_key(desc)).max() <= 0.1  # cells at sector edges may change sides
        dist, yaw = descriptor_distance(desc, other)
        assert dist <= 0.2
        err = math.atan2(math.sin(yaw + turn), math.cos(yaw + turn))  # the first frame's heading in the turned one
        assert abs(err) <= math.radians(6.0) + 1e-9  # within one sector
    elsewhere = scan_context(_room_points(np.random.default_rng(1)) * np.array([1.8, 0.6]))
    assert descriptor_distance(desc, elsewhere)[0] > dist


def _square_chain() -> OdometryChain:
    chain = OdometryChain()
    for _side in range(4):
        for k in range(10):
            chain.append([1.0, 0.0, math.pi / 2 if k == 9 else 0.0])
    return chain


def test_the_chain_covariance_of_a_stretch_is_that_of_composing_its_steps() -> None:
    """The prefix-sum covariance of T_i⁻¹ T_j equals first-order composition of the steps' own covariances, and a
    Monte Carlo of the noisy steps agrees with it."""
    rng = np.random.default_rng(0)
    steps = [np.array([1.0, 0.1 * rng.standard_normal(), 0.3 * rng.standard_normal()]) for _ in range(12)]
    chain = OdometryChain()
    for s in steps:
        chain.append(s)
    i, j = 3, 11
    rel, cov = chain.relative(i, j)
    q = [np.diag(odometry_sigmas(s) ** 2) for s in steps[i:j]]
    rel2, cov2 = compose_with_covariance(list(zip(steps[i:j], q)))
    assert np.allclose(rel, rel2) and np.allclose(cov, cov2, atol=1e-12)
    samples = []
    for _ in range(2000):
        pose = np.zeros(3)
        for s, c in zip(steps[i:j], q):
            pose = compose(compose(pose, s), rng.multivariate_normal(np.zeros(3), c))
        samples.append(log_map(between(rel, pose)))
    assert np.allclose(np.cov(np.array(samples).T), cov, rtol=0.2, atol=1e-5)
    back, cov_back = chain.relative(j, i)
    assert np.allclose(compose(rel, back), 0.0, atol=1e-12) and np.allclose(np.trace(cov_back), np.trace(cov), rtol=0.5)


def test_verification_refuses_a_look_alike_and_keeps_the_agreeing_closures() -> None:
    chain = _square_chain()
    cov = np.diag([0.05**2, 0.05**2, 0.01**2])
    true = [Closure(a, b, between(chain.poses[a], chain.poses[b]), cov) for a, b in ((0, 40), (1, 39), (5, 35))]
    # A look-alike: node 30 matched onto node 8, 5 m away in truth, as if it were the same place.
    look_alike = Closure(8, 30, np.zeros(3), cov)
    verifier = ClosureVerifier(16.3, chain)
    assert verifier.refuted([*true, look_alike]) == [3]
    assert verifier.refuted([look_alike, *true]) == [0]  # order does not save it


def test_verification_settles_an_ambiguous_pair_by_the_closures_that_agree() -> None:
    """Node 39 matches two places, each alone plausible under a loose odometry model; only one agrees with the
    other closures."""
    chain = _square_chain()
    chain.sigma_scale = 20.0  # so loose that no closure fails the odometry check on its own
    cov = np.diag([0.05**2, 0.05**2, 0.01**2])
    right = Closure(1, 39, between(chain.poses[1], chain.poses[39]), cov)
    wrong = Closure(3, 39, between(chain.poses[1], chain.poses[39]), cov)  # the same view, 2 m further on
    support = [Closure(a, b, between(chain.poses[a], chain.poses[b]), cov) for a, b in ((0, 40), (5, 35))]
    verifier = ClosureVerifier(16.3, chain)
    assert verifier.plausible(wrong) and verifier.plausible(right)
    assert verifier.refuted([wrong, right, *support]) == [0]


def _node_truth(mapper: SemanticGraphMapper, t: np.ndarray, truth: np.ndarray) -> np.ndarray:
    return truth[np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)]


@pytest.fixture(scope="module")
def twin_tour():
    events, t, truth = drive(twin_rooms(), twin_path())
    return events, t, truth


def _joins_the_twins(mapper: SemanticGraphMapper, at: np.ndarray) -> list[bool]:
    in_a, in_b = at[:, 0] < 6.5, at[:, 0] > TWIN_B
    joined = []
    for p in mapper.particles:
        links = [f.keys for f in p.poses.factors if f.kind == "constraint"]
        joined.append(any((in_a[a] and in_b[b]) or (in_b[a] and in_a[b]) for a, b in links))
    return joined


def test_identical_rooms_at_the_ends_of_a_corridor_are_not_joined(twin_tour) -> None:
    events, t, truth = twin_tour
    cfg = SemmapConfig(particles=ParticleConfig(count=3, seed=0)).with_overrides({"place_recognition.enabled": True})
    naive = SemanticGraphMapper(cfg).run(events)
    at = _node_truth(naive, t, truth)
    assert all(_joins_the_twins(naive, at)), "the world must be a trap: unverified place recognition joins A and B"

    cfg = SemmapConfig(particles=ParticleConfig(count=3, seed=0)).with_overrides(VERIFIED)
    mapper = SemanticGraphMapper(cfg).run(events)
    assert not any(_joins_the_twins(mapper, at))
    assert all(p.closures_refuted > 0 for p in mapper.particles)
    # The rooms stay apart in the map: B's first node still lies about 30 m from A's corresponding node.
    first_b = int(np.flatnonzero(at[:, 0] > TWIN_B)[0])
    twin = int(np.argmin(np.hypot(*(at[:first_b, :2] - (at[first_b, :2] - [TWIN_B, 0.0])).T)))
    for p in mapper.particles:
        assert np.hypot(*(p.est[first_b, :2] - p.est[twin, :2])) > 0.8 * TWIN_B
        rooms_a, rooms_b = twin_room_regions(p.topology.region_of, at)  # nor do their regions merge (the
        assert rooms_a and rooms_b and not rooms_a & rooms_b, (rooms_a, rooms_b)  # corridor's pieces may)

def test_identical_rooms_are_kept_apart_by_submap_verification_when_odometry_cannot_refute(twin_tour) -> None:
    """The odometry model loose enough that the odometry check and PCM admit the look-alike (as on ACES, where
    systematic drift forces a loose model): the submap tests (closure_submaps) refuse it. Inside the rooms the
    scans are identical; the submaps of 10 nodes either side reach the corridor, whose end wall lies where the
    other room's corridor was seen empty."""
    events, t, truth = twin_tour
    loose = {**VERIFIED, "closures.odometry_sigma_scale": 50.0}
    cfg = SemmapConfig(particles=ParticleConfig(count=3, seed=0)).with_overrides(loose)
    today = SemanticGraphMapper(cfg).run(events)
    at = _node_truth(today, t, truth)
    assert all(_joins_the_twins(today, at)), "the trap: PCM with a loose odometry model joins A and B"

    cfg = cfg.with_overrides({"closures.submap_fitness": 0.5})
    mapper = SemanticGraphMapper(cfg).run(events)
    assert not any(_joins_the_twins(mapper, at))
    first_b = int(np.flatnonzero(at[:, 0] > TWIN_B)[0])
    twin = int(np.argmin(np.hypot(*(at[:first_b, :2] - (at[first_b, :2] - [TWIN_B, 0.0])).T)))
    for p in mapper.particles:
        assert np.hypot(*(p.est[first_b, :2] - p.est[twin, :2])) > 0.8 * TWIN_B
        rooms_a, rooms_b = twin_room_regions(p.topology.region_of, at)
        assert rooms_a and rooms_b and not rooms_a & rooms_b, (rooms_a, rooms_b)


def test_submap_verification_accepts_the_true_revisit_and_refuses_the_twin(twin_tour) -> None:
    """The verdicts themselves: room B's second pass on its first (the true revisit) passes every test; a node of
    B just inside its door, on its twin in room A at the look-alike pose, fits as well but its submap's corridor
    end wall lies where A's corridor was seen empty."""
    events, t, truth = twin_tour
    cfg = SemmapConfig(particles=ParticleConfig(count=1, seed=0)).with_overrides({"closures.submap_fitness": 0.5})
    mapper = SemanticGraphMapper(cfg).run(events)
    at = _node_truth(mapper, t, truth)
    verifier = SubmapVerifier(cfg, mapper.evidence.store)
    in_b = np.flatnonzero(at[:, 0] > TWIN_B)
    first, last = int(in_b[0]), int(in_b[-1])
    ref = first + int(np.argmin(np.hypot(*(at[first : last - 5, :2] - at[last, :2]).T)))
    true = verifier.verify(ref, last, between(at[ref], at[last]), 2.0)
    assert true.accepted, true.reason
    inside = int(np.flatnonzero((at[:, 0] > TWIN_B) & (at[:, 1] < 5.0))[0])  # B's first node inside the room
    twin_a = int(np.argmin(np.hypot(*(at[:first, :2] - (at[inside, :2] - [TWIN_B, 0.0])).T)))
    # The pose a look-alike match finds: B's node where it would be if room A were room B.
    look_alike = verifier.verify(twin_a, inside, between(at[twin_a] + [TWIN_B, 0.0, 0.0], at[inside]), 2.0)
    assert look_alike.score >= 0.5  # the scans fit: only what lies beyond the room tells the places apart
    assert not look_alike.accepted and "conflict" in look_alike.reason


RING_PATH = [(4.0, 1.5), (1.5, 1.5), (1.5, 13.5), (19.5, 13.5), (19.5, 1.5), (1.5, 1.5), (1.5, 6.0)]


def test_a_loop_driven_on_drifting_odometry_is_closed() -> None:
    """64 m around a ring corridor with odometry turning 0.015 rad too much per metre and 3 % long: the return
    is 9 m and 1 rad off the start, beyond the spatial window; appearance finds it and the loop closes."""
    events, t, truth = drive(ring_corridor(), RING_PATH)
    events = drift(events, turn_per_m=0.015, scale=1.03)
    options = {**VERIFIED, "nodes.register_consecutive": False}  # odometry between nodes: the drift stays in
    cfg = SemmapConfig(particles=ParticleConfig(count=3, seed=0)).with_overrides(options)
    mapper = SemanticGraphMapper(cfg).run(events)
    at = _node_truth(mapper, t, truth)
    last = len(mapper.nodes) - 1
    odometry = np.array([n.odom for n in mapper.nodes])
    drifted = between(odometry[0], odometry[last]) - between(at[0], at[last])
    assert np.hypot(*drifted[:2]) > 6.0 and abs(drifted[2]) > 0.8  # the drift is large
    p = mapper.ml_particle()
    assert any(f.kind == "constraint" and min(f.keys) < 8 and max(f.keys) > last - 8 for f in p.poses.factors)
    err = between(p.est[0], p.est[last]) - between(at[0], at[last])
    assert np.hypot(*err[:2]) < 0.5 and abs(math.atan2(math.sin(err[2]), math.cos(err[2]))) < 0.1


def test_the_options_are_off_by_default() -> None:
    t = SemmapConfig()
    assert t.closures.pcm_chi2 is None and not t.place_recognition.enabled and t.closures.submap_fitness is None


def test_the_odometry_check_refuses_a_look_alike_before_it_becomes_a_constraint() -> None:
    """``closures.odometry_chi2``: a closure at the constraint floor against dead reckoning alone; the true revisits
    pass, the look-alike 5 m off after a short walk does not, whatever the order; off by default."""
    from mapping.filter.closure_verification import odometry_refuted

    chain = _square_chain()
    t = SemmapConfig()
    assert t.closures.odometry_chi2 is None
    m = t.region_match
    floor = np.diag([m.sigma_xy**2, m.sigma_xy**2, m.sigma_theta**2])
    true = [Closure(a, b, between(chain.poses[a], chain.poses[b]), floor) for a, b in ((0, 40), (1, 39), (5, 35))]
    look_alike = Closure(8, 30, np.zeros(3), floor)
    assert odometry_refuted(chain, [*true, look_alike], 12.0) == [3]
    assert odometry_refuted(chain, [look_alike, *true], 12.0) == [0]


def test_the_heading_test_refuses_a_place_match_turned_against_the_odometry_chain() -> None:
    """``place_recognition.max_heading_gap_deg``: node 40 revisits node 5's room with the chain's heading, node 60
    sees the same room turned by 90° where the chain has not turned (a corridor crossing that looks alike); both
    match by appearance, only the first passes the heading test."""
    from mapping.filter.place_recognition import PlaceIndex, PlaceRecognizer

    rng = np.random.default_rng(1)
    room = _room_points(rng)
    poses = np.array([[0.7 * k, 0.0, 0.0] for k in range(70)])
    poses[40] = [0.2, 0.1, 0.05]  # back at the room (node 5 at the origin), 3° of chain heading drift
    scans = [rng.uniform(-6.0, 6.0, size=(300, 2)) for _ in range(70)]  # clutter: no two alike
    scans[5] = room
    scans[40] = transform_points(np.array([0.0, 0.0, -0.05]), room)  # the room in node 40's frame
    scans[60] = transform_points(np.array([0.0, 0.0, -math.pi / 2]), room)  # turned by 90°, the chain straight
    relatives = [poses[0], *(between(a, b) for a, b in zip(poses[:-1], poses[1:]))]

    def matched(gap: float | None) -> dict[int, list[int]]:
        places = PlaceRecognizer(PlaceIndex(submap_nodes=0), 0.35, 30, 5, max_heading_gap_deg=gap)
        places.catch_up(relatives, scans)
        return {n: [m.node for m in places.matches(n)] for n in (40, 60)}

    assert matched(None) == {40: [5], 60: [5]}  # appearance alone takes the turned look-alike too
    assert matched(45.0) == {40: [5], 60: []}
    assert SemmapConfig().place_recognition.max_heading_gap_deg is None
    assert SemmapConfig().place_recognition.submap_nodes == 3  # the descriptor's submap as before
