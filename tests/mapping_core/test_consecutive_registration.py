"""The registered odometry chain where the consecutive scan match fails: slipped odometry (recovery search) and a
corridor (degenerate match fused with the motion model), on ray-cast scans; and fuse_with_prior itself."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import NodeConfig, SemmapConfig
from mapping.events import ScanEvent
from mapping.filter.node_store import NodeStore
from mapping.filter.nodes import Node
from mapping.filter.scan_matching import fuse_with_prior, without_weak_axis
from mapping.geometry import between, compose, wrap_angle

_SCAN = ScanEvent(t=0.0, angle_min=0.0, angle_increment=0.01, range_min=0.0, range_max=10.0, ranges=[1.0])


def _edge(layout, rng, true_a, true_b, odom_b, nodes: NodeConfig) -> tuple[np.ndarray, np.ndarray]:
    """The registered edge of node 1 (truly at ``true_b``, odometry ``odom_b``) from node 0 (at ``true_a``, odometry
    at its true pose), and its sigmas."""
    store = NodeStore(SemmapConfig(nodes=nodes))
    for k, (truth, odom) in enumerate(((true_a, true_a), (true_b, odom_b))):
        pts = layout.cast(np.asarray(truth, dtype=float), rng=rng)
        store.add_node(Node(id=k, t=float(k), odom=np.asarray(odom, dtype=float), points=pts, scan=_SCAN))
    return store.odometry_edge(1)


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
