"""The registered odometry chain where the consecutive scan match fails: slipped odometry (recovery search) and a
corridor (degenerate match fused with the motion model), on ray-cast scans; and fuse_with_prior itself."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import NodeConfig, SemmapConfig
from mapping.events import ScanEvent
from mapping.filter.node_store import NodeStore, guess_chi2
from mapping.filter.nodes import Node
from mapping.filter.scan_matching import fuse_with_prior, without_weak_axis
from mapping.geometry import between, compose, wrap_angle

_SCAN = ScanEvent(t=0.0, angle_min=0.0, angle_increment=0.01, range_min=0.0, range_max=10.0, ranges=[1.0])


def _store(layout, rng, true_a, true_b, odom_b, nodes: NodeConfig, second=None) -> NodeStore:
    """Node 0 at ``true_a`` (odometry at its true pose) and node 1 truly at ``true_b`` with odometry ``odom_b``;
    node 1's scan is ``second`` when given (points in its frame), else cast in ``layout``."""
    store = NodeStore(SemmapConfig(nodes=nodes))
    for k, (truth, odom) in enumerate(((true_a, true_a), (true_b, odom_b))):
        pts = layout.cast(np.asarray(truth, dtype=float), rng=rng) if k == 0 or second is None else second
        store.add_node(Node(id=k, t=float(k), odom=np.asarray(odom, dtype=float), points=pts, scan=_SCAN))
    return store


def _edge(layout, rng, true_a, true_b, odom_b, nodes: NodeConfig) -> tuple[np.ndarray, np.ndarray]:
    """The registered edge of node 1 from node 0 (see :func:`_store`), and its sigmas."""
    return _store(layout, rng, true_a, true_b, odom_b, nodes).odometry_edge(1)


def test_slipped_odometry_is_found_by_the_recovery_search(room, rng):
    # The wheels report 1.1 m forward; the robot moved 0.2 m (wheel slip, as FR079 has at some nodes).
    a = np.array([3.0, 2.5, 0.2])
    b = compose(a, [0.2, 0.05, np.deg2rad(3.0)])
    odom_b = compose(a, [1.1, 0.0, np.deg2rad(3.0)])
    truth = between(a, b)
    off, _ = _edge(room, rng, a, b, odom_b, NodeConfig())
    on, sig = _edge(room, rng, a, b, odom_b, NodeConfig(register_recovery="correlative"))
    # Without the recovery the chain takes the odometry (ICP from a guess 0.9 m off does not converge near it).
    assert np.hypot(*(off[:2] - truth[:2])) > 0.8
    assert np.hypot(*(on[:2] - truth[:2])) < 0.03
    assert abs(wrap_angle(on[2] - truth[2])) < np.deg2rad(0.5)
    assert (sig < 0.05).all()  # a converged match's sigmas, not the motion model's


def test_the_store_holds_one_prepared_scan_however_many_recoveries(room, rng):
    # Every edge slips (odometry 1.1 m, truth 0.2 m), so every node is searched again with the correlative
    # recovery, which builds the reference's likelihood field; only the newest reference may stay held.
    store = NodeStore(SemmapConfig(nodes=NodeConfig(register_recovery="correlative")))
    truth, odom = np.array([2.0, 2.5, 0.0]), np.array([2.0, 2.5, 0.0])
    for k in range(6):
        pts = room.cast(truth, rng=rng)
        store.add_node(Node(id=k, t=float(k), odom=odom.copy(), points=pts, scan=_SCAN))
        truth, odom = compose(truth, [0.2, 0.0, 0.0]), compose(odom, [1.1, 0.0, 0.0])
    assert store.held_references == (4,)
    edge, _ = store.odometry_edge(5)
    assert np.hypot(*(edge[:2] - [0.2, 0.0])) < 0.05  # the recovery still registered the last edge


def test_corridor_match_keeps_its_heading_and_follows_odometry_along_the_axis(corridor, rng):
    # A featureless corridor: the match pins the heading and the lateral offset, not the travel. Odometry's heading
    # is 6° wrong; its travel (1.0 m for 1.05 m) is what the chain can know along the corridor.
    a = np.array([30.0, 1.0, 0.0])
    b = compose(a, [1.05, 0.1, np.deg2rad(2.0)])
    odom_b = compose(a, [1.0, 0.1, np.deg2rad(8.0)])
    truth, guess = between(a, b), between(a, odom_b)
    off, _ = _edge(corridor, rng, a, b, odom_b, NodeConfig())
    on, sig = _edge(corridor, rng, a, b, odom_b, NodeConfig(register_degenerate=True))
    np.testing.assert_allclose(off, guess)  # degenerate: refused, the odometry edge with its 6° error
    assert abs(wrap_angle(on[2] - truth[2])) < np.deg2rad(0.5)
    assert abs(on[0] - guess[0]) < 0.05  # along the corridor: the odometry
    assert sig[0] > 0.03 and sig[2] < np.deg2rad(0.5)  # uncertain along the axis, sure of the heading


def test_fuse_with_prior_is_the_product_of_two_gaussians():
    info = np.diag([1e6, 1e-6, 1e4])  # the match sees y and θ barely / well: a corridor along y
    pose, prior, sigmas = np.array([1.0, 2.0, 0.1]), np.array([1.2, 3.0, 0.3]), np.array([0.1, 0.1, 0.1])
    fused, cov = fuse_with_prior(pose, info, prior, sigmas)
    w = info.diagonal() / (info.diagonal() + 1.0 / sigmas**2)
    np.testing.assert_allclose(fused, w * pose + (1 - w) * prior, atol=1e-9)
    np.testing.assert_allclose(cov, np.diag(1.0 / (info.diagonal() + 1.0 / sigmas**2)), atol=1e-15)
    # The prior's angle is taken within π of the match's.
    fused, _ = fuse_with_prior([0, 0, np.pi - 0.05], np.diag([1, 1, 1.0 / 0.1**2]), [0, 0, -np.pi + 0.05], sigmas)
    assert abs(wrap_angle(fused[2] - np.pi)) < 1e-9
    with pytest.raises(ValueError, match="prior_sigmas"):
        fuse_with_prior(pose, info, prior, [0.1, 0.0, 0.1])



def test_without_weak_axis_removes_only_the_weakest_translation():
    # A corridor along 30°: the translational information is tiny along (cos 30°, sin 30°), large across it.
    u, n = np.array([np.cos(np.pi / 6), np.sin(np.pi / 6)]), np.array([-np.sin(np.pi / 6), np.cos(np.pi / 6)])
    info = np.zeros((3, 3))
    info[:2, :2] = 50.0 * np.outer(u, u) + 1e5 * np.outer(n, n)
    info[2, 2], info[:2, 2], info[2, :2] = 1e4, 30.0 * n, 30.0 * n
    out = without_weak_axis(info)
    along = np.array([u[0], u[1], 0.0])
    np.testing.assert_allclose(out @ along, 0.0, atol=1e-9)  # nothing left along the corridor
    across = np.array([n[0], n[1], 0.0])
    assert across @ out @ across == pytest.approx(1e5)
    assert out[2, 2] == pytest.approx(1e4)
    np.testing.assert_allclose(out, out.T)


def _cluttered(points: np.ndarray, rng: np.random.Generator, fraction: float = 0.5) -> np.ndarray:
    """A ``fraction`` of the returns cut short (people and clutter in front of the walls): a match's inlier fraction
    falls below the loop-closure verdict's 0.6, above a relaxed 0.3."""
    out = points.copy()
    idx = rng.choice(len(out), int(fraction * len(out)), replace=False)
    out[idx] *= rng.uniform(0.3, 0.8, (len(idx), 1))
    return out


_RELAXED = NodeConfig(register_min_fitness=0.3)
_GUARDED = NodeConfig(register_min_fitness=0.3, register_odometry_chi2=16.3)


def test_the_odometry_check_refuses_a_relaxed_match_that_slides_away_from_right_odometry(room, rng):
    # The odometry is right, but what the second scan sees has moved 0.35 m (a long cabinet row, a parked
    # trolley, a crowd: fr-clinic's wide open halls): the low-fitness match aligns to it and slides 0.35 m.
    a = np.array([3.0, 2.0, 0.3])
    b = compose(a, [0.9, 0.1, np.deg2rad(20.0)])
    truth = between(a, b)
    moved = type(room)(room.segments + np.array([0.35, 0.0, 0.35, 0.0]))
    second = _cluttered(moved.cast(b, rng=rng), rng)
    strict = _store(room, rng, a, b, b, NodeConfig(), second)
    relaxed = _store(room, rng, a, b, b, _RELAXED, second)
    guarded = _store(room, rng, a, b, b, _GUARDED, second)
    assert strict.edge_source(1) == "odometry"  # below scan_match.min_fitness: refused
    assert relaxed.edge_source(1) == "relaxed"
    assert np.hypot(*(relaxed.odometry_edge(1)[0][:2] - truth[:2])) > 0.25  # the relaxed verdict keeps the slide
    assert guarded.edge_source(1) == "odometry"
    np.testing.assert_allclose(guarded.odometry_edge(1)[0], truth, atol=1e-12)  # the (right) odometry edge
    np.testing.assert_allclose(guarded.odometry_edge(1)[1], strict.odometry_edge(1)[1])  # and its sigmas


def test_the_odometry_check_keeps_a_relaxed_match_that_corrects_the_heading_after_a_turn(room, rng):
    # The scan match is right and the odometry's heading is 6° off after the turn (Intel's odometry is 5-12° off
    # after its turns): the check, with the motion model's heading sigma tripled, keeps the match.
    a = np.array([3.0, 2.0, 0.3])
    b = compose(a, [0.9, 0.1, np.deg2rad(20.0)])
    odom_b = compose(a, [0.9, 0.1, np.deg2rad(26.0)])
    truth = between(a, b)
    second = _cluttered(room.cast(b, rng=rng), rng)
    guarded = _store(room, rng, a, b, odom_b, _GUARDED, second)
    assert guarded.edge_source(1) == "relaxed"
    edge, sig = guarded.odometry_edge(1)
    assert np.hypot(*(edge[:2] - truth[:2])) < 0.02
    assert abs(wrap_angle(edge[2] - truth[2])) < np.deg2rad(0.5)
    assert (sig < 0.05).all()


def test_the_odometry_check_also_guards_the_recovery_search(room, rng):
    # The recovery finds the slipped odometry's truth 0.9 m away: right here, but beyond the check's bound, so a
    # guarded store keeps the odometry (the check trades FR079's slips for fr-clinic's wrong recoveries).
    a = np.array([3.0, 2.5, 0.2])
    b = compose(a, [0.2, 0.05, np.deg2rad(3.0)])
    odom_b = compose(a, [1.1, 0.0, np.deg2rad(3.0)])
    recovered = _store(room, rng, a, b, odom_b, NodeConfig(register_recovery="correlative"))
    guarded = _store(room, rng, a, b, odom_b, NodeConfig(register_recovery="correlative", register_odometry_chi2=16.3))
    assert recovered.edge_source(1) == "recovered"
    assert guarded.edge_source(1) == "odometry"
    np.testing.assert_allclose(guarded.odometry_edge(1)[0], between(a, odom_b), atol=1e-12)


def test_guess_chi2_wraps_the_heading():
    sig = np.array([0.05, 0.05, 0.1])
    assert guess_chi2([0.1, 0.0, np.pi - 0.05], [0.0, 0.0, -np.pi + 0.05], sig) == pytest.approx(4.0 + 1.0)


def _three(room, rng, headings_deg, nodes: NodeConfig) -> NodeStore:
    """Three nodes 0.7 m apart along x in the room (node 2's odometry heading 6° off, its scan cluttered so its match
    to node 1 passes only a relaxed verdict); node k's true heading is ``headings_deg[k]``."""
    store = NodeStore(SemmapConfig(nodes=nodes))
    for k, x in enumerate((2.8, 3.5, 4.2)):
        truth = np.array([x, 3.0 - 0.2 * k, np.deg2rad(headings_deg[k])])
        odom = truth + [0.0, 0.0, np.deg2rad(6.0) if k == 2 else 0.0]
        pts = room.cast(truth, rng=rng)
        store.add_node(Node(id=k, t=float(k), odom=odom, points=_cluttered(pts, rng, 0.4) if k == 2 else pts, scan=_SCAN))
    return store


_TRIANGLE = NodeConfig(register_min_fitness=0.3, register_triangle_deg=2.0)


def test_the_triangle_keeps_a_relaxed_match_that_the_scan_two_nodes_back_confirms(room, rng):
    store = _three(room, rng, (-10.0, -5.0, 0.0), _TRIANGLE)
    assert store.edge_source(2) == "relaxed"
    edge, _ = store.odometry_edge(2)
    truth = between([3.5, 2.8, np.deg2rad(-5.0)], [4.2, 2.6, 0.0])
    assert abs(wrap_angle(edge[2] - truth[2])) < np.deg2rad(0.5)  # the match, not the 6° wrong odometry


def test_the_triangle_refuses_a_relaxed_match_that_the_scan_two_nodes_back_cannot_confirm(room, rng):
    # Node 0 looks the other way (a 180° laser): nothing it saw is in node 2's scan, so node 2's low-fitness match
    # to node 1 has no second opinion and the edge is the odometry; without the triangle the match is kept.
    unchecked = _three(room, rng, (180.0, -5.0, 0.0), NodeConfig(register_min_fitness=0.3))
    store = _three(room, np.random.default_rng(12345), (180.0, -5.0, 0.0), _TRIANGLE)
    assert unchecked.edge_source(2) == "relaxed"
    assert store.edge_source(2) == "odometry"
    assert store.triangle_gap(store.nodes[2], unchecked.odometry_edge(2)[0], {"min_fitness": 0.3}) is None
    np.testing.assert_allclose(store.odometry_edge(2)[0], between(store.nodes[1].odom, store.nodes[2].odom))
