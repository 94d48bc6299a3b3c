"""The turned alternative of the ambiguity test (``place_recognition.turned_alternative_ratio``, issue 18): in a
straight corridor symmetric under a half turn, a look-alike that puts the robot turned by 180° (ACES's 14-161 and
186-270) passes the chain and the ambiguity test, whose landscape spans ±2 m and ±10° only; scored turned by 180°
too, it is refused, while a right closure at an L-corner still passes."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import Layout, _box

from mapping.config import SemmapConfig
from mapping.events import ScanEvent
from mapping.filter.node_store import NodeStore
from mapping.filter.nodes import Node
from mapping.filter.place_verification import passes, place_verifier
from mapping.geometry import between

_SCAN = ScanEvent(t=0.0, angle_min=0.0, angle_increment=0.01, range_min=0.0, range_max=10.0, ranges=[1.0])


def _store(layout: Layout, path: np.ndarray, config: SemmapConfig) -> NodeStore:
    """A node every step of ``path`` (true odometry), its scan ray-cast in ``layout``."""
    rng = np.random.default_rng(0)
    store = NodeStore(config)
    for i, pose in enumerate(path):
        store.add_node(Node(id=i, t=float(i), odom=pose, points=layout.cast(pose, rng=rng), scan=_SCAN))
    return store


def _config(ratio: float | None, pivot: str = "centroid", window: float = 2.0) -> SemmapConfig:
    return SemmapConfig().with_overrides({"place_recognition.submap_fitness": 0.5,
                                          "place_recognition.submap_tests": "chain_ambiguity",
                                          "place_recognition.turned_alternative_ratio": ratio,
                                          "place_recognition.turned_alternative_pivot": pivot,
                                          "place_recognition.turned_alternative_window_m": window})


@pytest.mark.parametrize("pivot, window, ratio", [("centroid", 2.0, 0.9), ("node", 4.0, 0.8)])
def test_a_corridor_turned_by_180_degrees_is_refused_only_with_the_turned_alternative(pivot: str, window: float,
                                                                                       ratio: float) -> None:
    """A 20 × 2 m corridor whose walls and two pairs of pillars are symmetric about its middle, driven there and back:
    the node at x = 9 on the way back (facing −x) sees what the node at x = 11 on the way out saw. The look-alike
    "the first stands where the second stood" has a chain of 21 agreeing scans and one peak; the turned alternative
    scores above 0.9 of that peak (turned about the centroid, ±2 m) or 0.8 (about the node, ±4 m)."""
    segs = _box(0, 0, 20, 2)
    for x0, y0, x1, y1 in [(5.0, 0.0, 5.4, 0.3), (8.0, 1.7, 8.3, 2.0)]:
        segs += _box(x0, y0, x1, y1) + _box(20 - x1, 2 - y1, 20 - x0, 2 - y0)
    path = np.array([(x, 1.0, 0.0) for x in np.arange(1.0, 19.01, 0.5)]
                    + [(x, 1.0, np.pi) for x in np.arange(19.0, 0.99, -0.5)])
    ref, cur = 20, 57  # (11, 1, 0) on the way out, (9, 1, π) on the way back
    assert np.allclose(path[ref], (11, 1, 0)) and np.allclose(path[cur], (9, 1, np.pi))
    for turned_ratio, passed in [(None, True), (ratio, False)]:
        cfg = _config(turned_ratio, pivot, window)
        verdict = place_verifier(cfg, _store(Layout(np.array(segs, dtype=float)), path, cfg)).verify(
            ref, cur, np.zeros(3), 4.0)
        assert verdict.chain >= cfg.closures.chain_nodes and verdict.second < cfg.closures.ambiguity_ratio * verdict.peak
        assert passes(verdict, cfg) is passed, (turned_ratio, verdict)


@pytest.mark.parametrize("pivot, window, ratio", [("centroid", 2.0, 0.9), ("node", 4.0, 0.8)])
def test_a_right_closure_at_an_l_corner_still_passes_with_the_turned_alternative(pivot: str, window: float,
                                                                                 ratio: float) -> None:
    """An L of two 2 m wide corridors driven twice: the second pass's node at the corner on the first's, at their true
    relative pose, passes with the turned alternative on (the corner turned by 180° fits far worse)."""
    segs = [(0, 0, 12, 0), (12, 0, 12, 12), (0, 2, 10, 2), (10, 2, 10, 12), (0, 0, 0, 2), (10, 12, 12, 12)]
    lap = [(x, 1.0, 0.0) for x in np.arange(1.0, 10.51, 0.5)] + [(11.0, y, np.pi / 2) for y in np.arange(1.5, 11.01, 0.5)]
    path = np.array(lap + [(x + 0.1, y - 0.05, th + 0.02) for x, y, th in lap])
    ref, cur = 21, len(lap) + 21
    cfg = _config(ratio, pivot, window)
    verdict = place_verifier(cfg, _store(Layout(np.array(segs, dtype=float)), path, cfg)).verify(
        ref, cur, between(path[ref], path[cur]), 4.0)
    assert verdict.turned < ratio * verdict.peak and passes(verdict, cfg), verdict
