"""Laser odometry for the node chain (``nodes.scan_odometry``): on ray-cast scans of a room driven in a loop with
wheel odometry that turns 4° per metre too much, the edges from every scan between two nodes recover the heading
the wheels lose; with the option off the chain is what it was."""

from __future__ import annotations

import numpy as np

from mapping.config import NodeConfig, SemmapConfig
from mapping.events import ScanEvent
from mapping.filter.laser_odometry import ScanOdometry
from mapping.filter.node_store import NodeStore
from mapping.filter.nodes import Node, PosedScan
from mapping.geometry import between, compose, wrap_angle

_SCAN = ScanEvent(t=0.0, angle_min=0.0, angle_increment=0.01, range_min=0.0, range_max=10.0, ranges=[1.0])
_BIAS = np.deg2rad(4.0)  # rad of heading the wheels add per metre travelled
_STEP = 0.1  # metres between scans


def _tour(room, rng) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    """A circle of radius 1.2 m about the room's middle, once round: true poses, biased wheel odometry and each
    scan's points, one scan every ``_STEP`` metres."""
    radius, centre = 1.2, np.array([4.0, 3.0])
    n = int(2 * np.pi * radius / _STEP)
    truth, odom, scans = [], [], []
    for i in range(n + 1):
        a = 2 * np.pi * i / n
        pose = np.array([*(centre + radius * np.array([np.cos(a), np.sin(a)])), a + np.pi / 2])
        if truth:
            step = between(truth[-1], pose)
            odom.append(compose(odom[-1], step + [0.0, 0.0, _BIAS * np.hypot(step[0], step[1])]))
        else:
            odom.append(pose.copy())
        truth.append(pose)
        scans.append(room.cast(pose, rng=rng))
    return truth, odom, scans


def _chain(room, rng, nodes: NodeConfig, *, posed: bool = True) -> tuple[NodeStore, list[int], list[np.ndarray]]:
    """The store fed as the mapper feeds it (a node every metre of odometry, then every scan as a posed scan;
    ``posed=False`` leaves the posed scans out), the scan index of every node and the true poses."""
    truth, odom, scans = _tour(room, rng)
    store = NodeStore(SemmapConfig(nodes=nodes))
    return store, _feed(store, odom, scans, posed=posed), truth


def _feed(store: NodeStore, odom: list[np.ndarray], scans: list[np.ndarray], *, posed: bool = True) -> list[int]:
    """Feed ``store`` as the mapper does (a node every metre of odometry, then every scan as a posed scan unless
    ``posed`` is False); the scan index of every node."""
    node_scans: list[int] = []
    travelled = 0.0
    for i, (o, pts) in enumerate(zip(odom, scans)):
        if i:
            travelled += float(np.hypot(*(o[:2] - odom[i - 1][:2])))
        if not node_scans or travelled >= 1.0:
            store.add_node(Node(id=len(node_scans), t=float(i), odom=o, points=pts, scan=_SCAN))
            node_scans.append(i)
            travelled = 0.0
        if posed:
            store.add_posed_scan(PosedScan(t=float(i), odom=o, points=pts, node=len(node_scans) - 1,
                                           laser_origin=np.zeros(2)))
    return node_scans


def _worst(store: NodeStore, node_scans: list[int], truth: list[np.ndarray]) -> tuple[float, float]:
    """The chain dead-reckoned from node 0 against the truth: the worst position (m) and heading (deg) error."""
    pose, worst_m, worst_deg = np.zeros(3), 0.0, 0.0
    for k in range(1, len(node_scans)):
        pose = compose(pose, store.odometry_edge(k)[0])
        true = between(truth[node_scans[0]], truth[node_scans[k]])
        worst_m = max(worst_m, float(np.hypot(*(pose[:2] - true[:2]))))
        worst_deg = max(worst_deg, float(np.degrees(abs(wrap_angle(pose[2] - true[2])))))
    return worst_m, worst_deg


def test_scan_odometry_recovers_the_heading_the_wheels_lose(room, rng):
    # The paper's chain (no node-to-node match), so the edges are the guesses themselves.
    wheels = _worst(*_chain(room, rng, NodeConfig(register_consecutive=False)))
    laser = _worst(*_chain(room, rng, NodeConfig(register_consecutive=False, scan_odometry=True)))
    assert wheels[1] > 20.0 and wheels[0] > 0.3  # 4°/m over the 7.5 m loop
    assert laser[1] < 1.5 and laser[0] < 0.05


def test_scan_odometry_matches_nearly_every_scan(room, rng):
    store, node_scans, _ = _chain(room, rng, NodeConfig(register_consecutive=False, scan_odometry=True))
    lo = store.scan_odometry
    assert lo is not None
    # One scan every 0.1 m (76 of them), each turning 5.2° by the wheels, past scan_odometry_step_deg: every scan
    # after the first is registered, nearly all matched.
    assert lo.registered + lo.fallbacks == 75
    assert lo.fallbacks <= 2


def test_with_the_option_off_the_posed_scans_leave_the_chain_as_it_was(room, rng):
    for nodes in (NodeConfig(), NodeConfig(register_consecutive=False)):
        fed, _, _ = _chain(room, np.random.default_rng(7), nodes)
        bare, _, _ = _chain(room, np.random.default_rng(7), nodes, posed=False)
        assert fed.scan_odometry is None
        for k in range(1, len(fed.nodes)):
            np.testing.assert_array_equal(fed.odometry_edge(k)[0], bare.odometry_edge(k)[0])
            np.testing.assert_array_equal(fed.odometry_edge(k)[1], bare.odometry_edge(k)[1])
        if not nodes.register_consecutive:  # the paper's edges: the wheel odometry between the nodes
            np.testing.assert_allclose(fed.odometry_edge(1)[0], between(fed.nodes[0].odom, fed.nodes[1].odom))


def _slipping_tour(room, rng, nodes: NodeConfig) -> tuple[float, float]:
    """The loop of :func:`_tour` with wheels right but for a 4° slip every tenth scan (ACES's doorways), every
    match short of the inlier fraction (``scan_odometry_min_fitness`` 1, as where the scans see much that is new):
    the worst position (m) and heading (deg) error of the chain."""
    truth, _, scans = _tour(room, rng)
    odom = [truth[0].copy()]
    for i in range(1, len(truth)):
        slip = np.deg2rad(4.0) if i % 10 == 0 else 0.0
        odom.append(compose(odom[-1], between(truth[i - 1], truth[i]) + [0.0, 0.0, slip]))
    store = NodeStore(SemmapConfig(nodes=nodes.model_copy(update={"register_consecutive": False,
                                                                   "scan_odometry": True,
                                                                   "scan_odometry_min_fitness": 1.0})))
    return _worst(store, _feed(store, odom, scans), truth)


def test_a_partial_match_keeps_the_heading_of_a_wheel_slip(room, rng):
    kept_wheels = _slipping_tour(room, np.random.default_rng(3), NodeConfig())
    slip = _slipping_tour(room, np.random.default_rng(3), NodeConfig(scan_odometry_slip_deg=1.5))
    assert kept_wheels[1] > 20.0  # seven 4° slips, each kept whole where the match is refused
    assert slip[1] < 2.0 and slip[0] < 0.1


def test_the_laser_odometry_counts_the_slips_it_keeps(room):
    """``ScanOdometry.slips`` counts the registered scans that kept a partial match's heading (what
    benchmarks/mapping/scan_odometry_audit.py lists against the corrected log): the loop's 4° slips, one each, and
    none with the option off, every match being partial."""
    truth, _, scans = _tour(room, np.random.default_rng(3))
    odom = [truth[0].copy()]
    for i in range(1, len(truth)):
        slip = np.deg2rad(4.0) if i % 10 == 0 else 0.0
        odom.append(compose(odom[-1], between(truth[i - 1], truth[i]) + [0.0, 0.0, slip]))
    counts = []
    for slip_deg in (None, 1.5):
        lo = ScanOdometry(SemmapConfig(nodes=NodeConfig(scan_odometry=True, scan_odometry_min_fitness=1.0,
                                                        scan_odometry_slip_deg=slip_deg)))
        for o, pts in zip(odom, scans):
            lo.push(pts, o, force=True)
        counts.append(lo.slips)
        assert lo.last_match is not None and lo.last_match.fitness < 1.0
    assert counts == [0, sum(1 for i in range(1, len(truth)) if i % 10 == 0)]


def _refused_slips(room, nodes: NodeConfig, *, slip_deg: float, max_iterations: int = 30) -> tuple[float, float]:
    """The loop of :func:`_tour` with wheels right but for a ``slip_deg`` slip every tenth scan, ICP capped at
    ``max_iterations``, the slip rule on (1.5°): the worst position (m) and heading (deg) error of the chain."""
    truth, _, scans = _tour(room, np.random.default_rng(3))
    odom = [truth[0].copy()]
    for i in range(1, len(truth)):
        slip = np.deg2rad(slip_deg) if i % 10 == 0 else 0.0
        odom.append(compose(odom[-1], between(truth[i - 1], truth[i]) + [0.0, 0.0, slip]))
    config = SemmapConfig(
        nodes=nodes.model_copy(update={"register_consecutive": False, "scan_odometry": True,
                                       "scan_odometry_slip_deg": 1.5}),
        scan_match={"max_iterations": max_iterations})
    store = NodeStore(config)
    return _worst(store, _feed(store, odom, scans), truth)


def test_a_slip_beyond_the_turn_bound_keeps_its_heading_while_driving(room):
    """12° slips (beyond ``scan_odometry_max_turn_deg``, 8°) are refused whole by the bound; with
    ``scan_odometry_slip_max_turn_deg`` the match's heading is kept while the wheels moved at least
    ``scan_odometry_slip_min_step_m`` (each step is 0.1 m), and not below it (turning on the spot)."""
    kept_wheels = _refused_slips(room, NodeConfig(), slip_deg=12.0)
    driving = _refused_slips(room, NodeConfig(scan_odometry_slip_max_turn_deg=25.0,
                                              scan_odometry_slip_min_step_m=0.05), slip_deg=12.0)
    on_the_spot = _refused_slips(room, NodeConfig(scan_odometry_slip_max_turn_deg=25.0,
                                                  scan_odometry_slip_min_step_m=0.5), slip_deg=12.0)
    assert kept_wheels[1] > 60.0  # seven 12° slips kept whole
    assert driving[1] < 2.0 and driving[0] < 0.1
    assert on_the_spot == kept_wheels


def test_a_match_that_runs_out_of_iterations_keeps_the_heading_of_a_slip(room):
    """With ICP capped at 3 iterations no match converges (the verdict refuses them all, the wheels' 4° slips
    kept whole); with ``scan_odometry_slip_oscillating`` a match that ran out of iterations near its minimum keeps
    the slip's heading."""
    refused = _refused_slips(room, NodeConfig(), slip_deg=4.0, max_iterations=3)
    oscillating = _refused_slips(room, NodeConfig(scan_odometry_slip_oscillating=True), slip_deg=4.0,
                                 max_iterations=3)
    assert refused[1] > 20.0
    assert oscillating[1] < 2.0 and oscillating[0] < 0.1
