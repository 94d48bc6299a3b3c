"""``nodes.register_consecutive_on_refusal``: with the laser odometry's edge guess, the node-to-node match refines
a node edge only where the laser odometry refused a scan's match since the previous node. On ray-cast scans of a
room driven in a circle (test_laser_odometry's tour, wheels 4° per metre wrong) the laser odometry refuses one scan
of 75, so all but at most one of the 7 edges are its own guess (the default matches most) and the others are the default's; a wheel
jump of 0.3 m at one scan (beyond ``scan_odometry_max_shift_m``) is refused, and that node's edge is the node match
again."""

from __future__ import annotations

import numpy as np

from mapping.config import NodeConfig, SemmapConfig
from mapping.filter.node_store import NodeStore
from mapping.geometry import compose
from tests.mapping_core.test_laser_odometry import _feed, _tour

_LO = {"scan_odometry": True}


def _store(odom: list[np.ndarray], scans: list[np.ndarray], **nodes: object) -> tuple[NodeStore, list[int]]:
    store = NodeStore(SemmapConfig(nodes=NodeConfig(**(_LO | nodes))))
    return store, _feed(store, odom, scans)


def test_edges_without_a_refusal_are_the_laser_odometrys(room, rng):
    _, odom, scans = _tour(room, rng)
    gated, _ = _store(odom, scans, register_consecutive_on_refusal=True)
    own, _ = _store(odom, scans, register_consecutive=False)
    matched, _ = _store(odom, scans)
    assert gated.scan_odometry is not None
    refusals = gated.scan_odometry.refusals
    nodes = range(1, len(gated.nodes))
    assert sum(matched.edge_source(k) == "match" for k in nodes) > len(nodes) // 2  # the default matches most
    kept = [k for k in nodes if gated.edge_source(k) != "odometry"]
    assert len(kept) <= refusals and len(kept) < len(nodes)
    for k in nodes:  # the laser odometry's own edge, or the default's node match where it refused
        want = matched if k in kept else own
        np.testing.assert_array_equal(gated.odometry_edge(k)[0], want.odometry_edge(k)[0])


def test_a_refused_scan_brings_the_node_match_back(room, rng):
    _, odom, scans = _tour(room, rng)
    jump = 45  # the wheels jump 0.3 m forward at this scan: its laser-odometry match lands beyond the 0.25 m bound
    jumped = odom[:jump] + [compose(o, [0.3, 0.0, 0.0]) for o in odom[jump:]]
    plain, plain_nodes = _store(odom, scans, register_consecutive_on_refusal=True)
    gated, node_scans = _store(jumped, scans, register_consecutive_on_refusal=True)
    assert gated.scan_odometry is not None and plain.scan_odometry is not None
    assert gated.scan_odometry.refusals > plain.scan_odometry.refusals
    at = next(k for k, i in enumerate(node_scans) if i >= jump)  # the first node at or after the jump
    assert gated.edge_source(at) == "match"
    assert plain.edge_source(next(k for k, i in enumerate(plain_nodes) if i >= jump)) == "odometry"


def test_match_sigmas_keep_the_laser_odometrys_pose_with_the_matchs_sigmas(room, rng):
    """``nodes.register_on_refusal_match_sigmas``: a gated edge keeps the laser odometry's pose and takes the
    default's node-match sigmas where that match is strict, far under the motion model's."""
    _, odom, scans = _tour(room, rng)
    plain, _ = _store(odom, scans, register_consecutive_on_refusal=True)
    sigmas, _ = _store(odom, scans, register_consecutive_on_refusal=True, register_on_refusal_match_sigmas=True)
    matched, _ = _store(odom, scans)
    gated = [k for k in range(1, len(plain.nodes)) if plain.edge_source(k) == "odometry"]
    strict = [k for k in gated if matched.edge_source(k) == "match"]
    assert strict
    for k in strict:
        np.testing.assert_array_equal(sigmas.odometry_edge(k)[0], plain.odometry_edge(k)[0])
        np.testing.assert_allclose(sigmas.odometry_edge(k)[1], matched.odometry_edge(k)[1])
        assert sigmas.odometry_edge(k)[1][2] < 0.5 * plain.odometry_edge(k)[1][2]


def test_sigma_gap_adds_the_match_and_laser_odometry_disagreement(room, rng):
    """``nodes.register_on_refusal_sigma_gap``: those sigmas plus the node match's gap from the laser odometry."""
    _, odom, scans = _tour(room, rng)
    on = {"register_consecutive_on_refusal": True, "register_on_refusal_match_sigmas": True}
    plain, _ = _store(odom, scans, **on)
    gap, _ = _store(odom, scans, **on, register_on_refusal_sigma_gap=True)
    matched, _ = _store(odom, scans)
    strict = [k for k in range(1, len(plain.nodes)) if plain.edge_source(k) == "odometry"
              and matched.edge_source(k) == "match"]
    assert strict
    for k in strict:
        d = np.abs(matched.odometry_edge(k)[0] - plain.odometry_edge(k)[0])
        np.testing.assert_array_equal(gap.odometry_edge(k)[0], plain.odometry_edge(k)[0])
        np.testing.assert_allclose(gap.odometry_edge(k)[1], plain.odometry_edge(k)[1] + d)
