"""Laser odometry with the wheels' increment driven backwards (``nodes.scan_odometry_reverse``): on ray-cast scans
of a room where the robot drives 3 m forward, backs 2 m along a gentle arc and drives on, with wheel odometry that
reports the backing as driving forward (as FR079's does at nodes 70, 76 and 111-113), the edges follow the scans
where the plain laser odometry keeps the wheels' wrong sign; a drive with right wheels is unchanged."""

from __future__ import annotations

import numpy as np

from mapping.config import NodeConfig, SemmapConfig
from mapping.events import ScanEvent
from mapping.filter.node_store import NodeStore
from mapping.filter.nodes import Node, PosedScan
from mapping.filter.reversed_odometry import ReversibleScanOdometry, reversed_increment
from mapping.filter.scan_matching import match_scans, prepare_reference
from mapping.geometry import between, compose, wrap_angle

_SCAN = ScanEvent(t=0.0, angle_min=0.0, angle_increment=0.01, range_min=0.0, range_max=10.0, ranges=[1.0])
_STEP = 0.2  # metres between scans (FR079's scans are 0.2-0.3 m apart while it backs up)


def _drive(room, rng, *, backing_reported_forward: bool) -> tuple[list[np.ndarray], list[np.ndarray], list]:
    """True poses, wheel odometry and scans: 15 steps forward along y = 3, 10 steps backwards turning 1.5° each,
    15 steps forward; the wheels report every step's turn, and the backing's translation with its sign flipped
    when ``backing_reported_forward``."""
    steps = [np.array([_STEP, 0.0, 0.0])] * 15
    steps += [np.array([-_STEP, 0.0, np.radians(1.5)])] * 10 + [np.array([_STEP, 0.0, 0.0])] * 15
    truth, odom = [np.array([1.5, 3.0, 0.0])], [np.array([1.5, 3.0, 0.0])]
    for s in steps:
        truth.append(compose(truth[-1], s))
        reported = reversed_increment(s) if backing_reported_forward and s[0] < 0 else s
        odom.append(compose(odom[-1], reported))
    return truth, odom, [room.cast(p, rng=rng) for p in truth]


def _chain(room, rng, nodes: NodeConfig, *, backing_reported_forward: bool = True):
    """The store fed as the mapper feeds it (a node every 5 scans, every scan a posed scan), the scan index of
    every node and the true poses."""
    truth, odom, scans = _drive(room, rng, backing_reported_forward=backing_reported_forward)
    store = NodeStore(SemmapConfig(nodes=nodes))
    node_scans: list[int] = []
    for i, (o, pts) in enumerate(zip(odom, scans)):
        if i % 5 == 0:
            store.add_node(Node(id=len(node_scans), t=float(i), odom=o, points=pts, scan=_SCAN))
            node_scans.append(i)
        store.add_posed_scan(PosedScan(t=float(i), odom=o, points=pts, node=len(node_scans) - 1,
                                       laser_origin=np.zeros(2)))
    return store, node_scans, truth


def _worst_edge(store: NodeStore, node_scans: list[int], truth: list[np.ndarray]) -> tuple[float, float]:
    """The worst node edge against the true relative pose: metres, degrees."""
    worst_m = worst_deg = 0.0
    for k in range(1, len(node_scans)):
        d = between(between(truth[node_scans[k - 1]], truth[node_scans[k]]), store.odometry_edge(k)[0])
        worst_m = max(worst_m, float(np.hypot(d[0], d[1])))
        worst_deg = max(worst_deg, float(np.degrees(abs(wrap_angle(d[2])))))
    return worst_m, worst_deg


def test_reversed_increment_negates_the_translation_and_keeps_the_turn():
    np.testing.assert_array_equal(reversed_increment(np.array([0.3, -0.1, 0.2])), [-0.3, 0.1, 0.2])


def test_backing_reported_as_forward_is_followed_by_the_scans(room, rng):
    # The paper's chain (no node-to-node match), so the edges are the laser odometry's guesses themselves.
    plain = NodeConfig(register_consecutive=False, scan_odometry=True)
    reverse = plain.model_copy(update={"scan_odometry_reverse": True})
    wrong, _ = _worst_edge(*_chain(room, rng, plain))
    store, node_scans, truth = _chain(room, rng, reverse)
    right_m, right_deg = _worst_edge(store, node_scans, truth)
    assert wrong > 1.5  # the backing's 1 m per node taken forward: 2 m off
    assert right_m < 0.05 and right_deg < 1.0
    lo = store.scan_odometry
    assert isinstance(lo, ReversibleScanOdometry) and lo.reversed >= 7  # most of the 10 backing scans


def test_right_wheels_give_the_same_chain_with_the_option(room):
    plain = NodeConfig(scan_odometry=True)
    reverse = plain.model_copy(update={"scan_odometry_reverse": True})
    a, _, _ = _chain(room, np.random.default_rng(3), plain, backing_reported_forward=False)
    b, _, _ = _chain(room, np.random.default_rng(3), reverse, backing_reported_forward=False)
    assert isinstance(b.scan_odometry, ReversibleScanOdometry) and b.scan_odometry.reversed == 0
    for k in range(1, len(a.nodes)):
        np.testing.assert_array_equal(a.odometry_edge(k)[0], b.odometry_edge(k)[0])


def test_the_forward_match_the_reversal_compares_with_is_the_laser_odometrys_own(room):
    # The reversal reuses ScanOdometry._match's forward ICP (its own min_fitness / min_conditioning) instead of an
    # ICP of its own at min_fitness = min_conditioning = 0: the verdict's thresholds must not move ICP's pose, fitness
    # or iterations, refused matches (the only ones the reversal sees) included.
    rng = np.random.default_rng(11)
    sm = SemmapConfig().scan_match
    odometry = ReversibleScanOdometry(SemmapConfig(nodes=NodeConfig(scan_odometry=True, scan_odometry_reverse=True)))
    own = odometry._match_config
    retry = sm.model_copy(update={"correlative": "off", "min_fitness": 0.0, "min_conditioning": 0.0})
    ref = prepare_reference(room.cast((1.5, 3.0, 0.0), rng=rng), config=sm)
    refused = 0
    for k in range(12):
        truth = np.array([1.5 + 0.1 * k, 3.0 - 0.05 * k, 0.03 * k])
        cur = odometry._thinned(room.cast(truth, rng=rng))
        guess = truth + rng.normal(0.0, [0.15, 0.15, 0.05])
        a = match_scans(ref, cur, initial=guess, config=own)
        b = match_scans(ref, cur, initial=guess, config=retry)
        np.testing.assert_array_equal(a.pose, b.pose)
        assert (a.fitness, a.iterations) == (b.fitness, b.iterations)
        refused += not a.converged
    assert refused >= 3  # the verdicts differ where the poses must not
