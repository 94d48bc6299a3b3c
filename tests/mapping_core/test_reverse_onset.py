"""A reversal of the laser odometry begins after a wheel stop (``nodes.scan_odometry_reverse_stop_m``): on ray-cast
scans of a room where the wheels report 2 m of backing as driving forward, the reversed matches are kept when the
robot stood still before it backed (as FR079's does) and the edges follow the scans; when the wheels never show a
stop (a robot cruising at a steady speed, fr-clinic's corridor) no reversal is kept and the wheels stay."""

from __future__ import annotations

import numpy as np

from mapping.config import NodeConfig, SemmapConfig
from mapping.events import ScanEvent
from mapping.filter.node_store import NodeStore
from mapping.filter.nodes import Node, PosedScan
from mapping.filter.reverse_onset import ReverseOnset
from mapping.filter.reversed_odometry import ReversibleScanOdometry, reversed_increment
from mapping.geometry import between, compose

_SCAN = ScanEvent(t=0.0, angle_min=0.0, angle_increment=0.01, range_min=0.0, range_max=10.0, ranges=[1.0])
_OPTION = NodeConfig(register_consecutive=False, scan_odometry=True, scan_odometry_reverse=True,
                     scan_odometry_reverse_stop_m=0.02)  # fmt: skip


def _store(room, rng, *, stop_scans: int) -> tuple[NodeStore, float]:
    """15 scans 0.2 m forward, ``stop_scans`` standing, 10 backing 0.2 m turning 1.5° (the wheels report them
    forward), 15 forward; a node every 5 scans. Returns the store and its worst node edge against the truth, m."""
    steps = [np.array([0.2, 0.0, 0.0])] * 15 + [np.zeros(3)] * stop_scans
    steps += [np.array([-0.2, 0.0, np.radians(1.5)])] * 10 + [np.array([0.2, 0.0, 0.0])] * 15
    truth, odom = [np.array([1.5, 3.0, 0.0])], [np.array([1.5, 3.0, 0.0])]
    for s in steps:
        truth.append(compose(truth[-1], s))
        odom.append(compose(odom[-1], reversed_increment(s) if s[0] < 0 else s))
    store, nodes = NodeStore(SemmapConfig(nodes=_OPTION)), []
    for i, (o, p) in enumerate(zip(odom, truth)):
        pts = room.cast(p, rng=rng)
        if i % 5 == 0:
            store.add_node(Node(id=len(nodes), t=float(i), odom=o, points=pts, scan=_SCAN))
            nodes.append(i)
        store.add_posed_scan(PosedScan(t=float(i), odom=o, points=pts, node=len(nodes) - 1, laser_origin=np.zeros(2)))
    worst = max(float(np.hypot(*between(between(truth[nodes[k - 1]], truth[nodes[k]]), store.odometry_edge(k)[0])[:2]))
                for k in range(1, len(nodes)))  # fmt: skip
    return store, worst


def test_a_reversal_after_a_stop_is_followed(room, rng):
    store, worst = _store(room, rng, stop_scans=5)
    lo = store.scan_odometry
    assert isinstance(lo, ReversibleScanOdometry) and lo.reversed >= 7  # most of the 10 backing scans
    assert worst < 0.05


def test_no_reversal_without_a_stop(room, rng):
    store, worst = _store(room, rng, stop_scans=0)
    lo = store.scan_odometry
    assert isinstance(lo, ReversibleScanOdometry) and lo.reversed == 0
    assert worst > 1.5  # the wheels' sign kept: what the option trades for fr-clinic's corridor


def test_the_window_counts_scans_since_the_stop_or_the_last_reversal():
    onset = ReverseOnset(NodeConfig(scan_odometry_reverse_stop_m=0.02, scan_odometry_reverse_stop_scans=2))
    pose = np.zeros(3)
    onset.scan(pose)
    assert not onset.allows()  # no stop seen yet
    onset.scan(pose)  # standing
    assert onset.allows()
    for _ in range(3):
        pose = compose(pose, np.array([0.2, 0.0, 0.0]))
        onset.scan(pose)
    assert not onset.allows()  # three scans of cruising since
    onset.reversed()
    assert onset.allows()
