"""The exported trajectory's scans between nodes with ``nodes.export_scan_odometry``: on ray-cast scans of a room
where the robot backs 2 m and the wheels report it as driving forward (FR079's nodes 70, 76, 111-113), the laser
odometry with ``scan_odometry_reverse`` follows the scans, but each in-between scan's registration to its node
starts from the wheels' pose, 0.5 m off per scan, beyond its reach: those scans are exported where the wheels put
them. From the laser odometry's pose they land within centimetres; with right wheels the option changes nothing."""

from __future__ import annotations

import numpy as np

from mapping.config import NodeConfig, SemmapConfig
from mapping.events import ScanEvent
from mapping.filter.node_store import NodeStore
from mapping.filter.nodes import Node, PosedScan
from mapping.filter.reversed_odometry import reversed_increment
from mapping.geometry import between, compose

_SCAN = ScanEvent(t=0.0, angle_min=0.0, angle_increment=0.01, range_min=0.0, range_max=10.0, ranges=[1.0])
_STEP = 0.25  # metres between scans (past the laser odometry's motion filter)


def _export(room, rng, *, option: bool, backing_reported_forward: bool = True) -> tuple[float, float]:
    """The store fed as the mapper feeds it (a node every 5 scans): worst in-between scan against the true pose in
    its node's frame (metres), and the worst node edge (metres; the option must not touch it)."""
    steps = [np.array([_STEP, 0.0, 0.0])] * 15
    steps += [np.array([-_STEP, 0.0, np.radians(1.5)])] * 10 + [np.array([_STEP, 0.0, 0.0])] * 15
    truth, odom = [np.array([1.5, 3.0, 0.0])], [np.array([1.5, 3.0, 0.0])]
    for s in steps:
        truth.append(compose(truth[-1], s))
        odom.append(compose(odom[-1], reversed_increment(s) if backing_reported_forward and s[0] < 0 else s))
    nodes = NodeConfig(register_consecutive=False, scan_odometry=True, scan_odometry_reverse=True,
                       export_scan_odometry=option)
    store = NodeStore(SemmapConfig(nodes=nodes))
    node_scans: list[int] = []
    for i, (o, p) in enumerate(zip(odom, truth)):
        pts = room.cast(p, rng=rng)
        if i % 5 == 0:
            store.add_node(Node(id=len(node_scans), t=float(i), odom=o, points=pts, scan=_SCAN))
            node_scans.append(i)
        store.add_posed_scan(PosedScan(t=float(i), odom=o, points=pts, node=len(node_scans) - 1,
                                       laser_origin=np.zeros(2)))
    rel = store.scan_relatives()
    scans = max(float(np.hypot(*between(between(truth[node_scans[k]], truth[i]), rel[i])[:2]))
                for i, k in enumerate(store.scan_node))
    edges = max(float(np.hypot(*between(between(truth[node_scans[k - 1]], truth[node_scans[k]]),
                                        store.odometry_edge(k)[0])[:2])) for k in range(1, len(node_scans)))
    return scans, edges


def test_scans_between_nodes_follow_the_laser_odometry(room):
    wheels, edges_off = _export(room, np.random.default_rng(5), option=False)
    laser, edges_on = _export(room, np.random.default_rng(5), option=True)
    assert wheels > 0.5  # the backing's in-between scans where the wheels put them
    assert laser < 0.05
    assert edges_on == edges_off < 0.05  # the chain itself is the same


def test_right_wheels_export_the_same_with_the_option(room):
    off, _ = _export(room, np.random.default_rng(3), option=False, backing_reported_forward=False)
    on, _ = _export(room, np.random.default_rng(3), option=True, backing_reported_forward=False)
    assert off < 0.05 and on < 0.05
