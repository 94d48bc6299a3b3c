"""Submap verdicts remembered by the bytes of their inputs (:mod:`mapping.filter.verification_memo`): a pair
verified again after the tour grew, with the same submaps, match pose and window, reuses the verdict, which is the
one a fresh verifier computes; a submap that changed is verified afresh."""

from __future__ import annotations

import math

import numpy as np
from loop_worlds import ring_corridor
from two_room_world import RES

from mapping.config import SemmapConfig
from mapping.filter.closure_submaps import SubmapVerifier
from mapping.filter.node_store import NodeStore
from mapping.filter.nodes import Node
from mapping.geometry import between, transform_points
from mapping.simulation.raycast import cast_rays

CONFIG = SemmapConfig().with_overrides({"closures.submap_fitness": 0.5, "nodes.register_consecutive": False})


def _walk(n: int) -> np.ndarray:
    """``n`` true poses 0.4 m apart along the ring corridor's lower leg and up its right one."""
    path = [(1.5 + 0.4 * k, 1.5, 0.0) for k in range(46)] + [(19.5, 1.5 + 0.4 * k, math.pi / 2) for k in range(1, 31)]
    return np.array(path[:n])


def _store(truth: np.ndarray) -> NodeStore:
    """A node store of one node a pose (odometry = truth; 361 beams of 12 m cast in the ring corridor)."""
    occ, store = ring_corridor(), NodeStore(CONFIG)
    angles = np.linspace(-math.pi, math.pi, 361, endpoint=False)
    for k, pose in enumerate(truth):
        _add(store, occ, k, pose, angles)
    return store


def _add(store: NodeStore, occ: np.ndarray, k: int, pose: np.ndarray, angles: np.ndarray) -> None:
    r = cast_rays(occ, RES, np.tile(pose[:2], (len(angles), 1)), pose[2] + angles, max_range=12.0)
    ok = np.isfinite(r)
    world = pose[:2] + r[ok, None] * np.c_[np.cos(pose[2] + angles[ok]), np.sin(pose[2] + angles[ok])]
    points = transform_points(between(pose, np.zeros(3)), world)  # world points in the node's frame
    store.add_node(Node(id=k, t=float(k), odom=pose.copy(), points=points, scan=None))  # type: ignore[arg-type]


def test_a_pair_verified_again_after_the_tour_grew_reuses_the_fresh_verdict() -> None:
    """Nodes 12 and 30 (submaps of ±10 nodes, both whole) verified at 50 nodes, then again at 51 (the verdict cache's
    node count differs): the memo takes the second, and it equals a fresh verifier's verdict at 51 nodes field for
    field."""
    truth = _walk(51)
    store = _store(truth[:50])
    verifier = SubmapVerifier(CONFIG, store)
    pose = between(truth[12], truth[30]) + np.array([0.03, -0.02, 0.01])
    first = verifier.verify(12, 30, pose, 2.0)
    assert (verifier.memo.hits, verifier.memo.misses) == (0, 1)
    _add(store, ring_corridor(), 50, truth[50], np.linspace(-math.pi, math.pi, 361, endpoint=False))
    again = verifier.verify(12, 30, pose, 2.0)
    assert (verifier.memo.hits, verifier.memo.misses) == (1, 1)
    fresh = SubmapVerifier(CONFIG, store).verify(12, 30, pose, 2.0)
    assert again == fresh == first and again.peak > 0.0


def test_a_submap_that_grew_is_verified_afresh() -> None:
    """The current node 45's submap is partial at 50 nodes (nodes 35-49) and grows by node 50: the same call at 51
    nodes is not taken from the memo, and it equals a fresh verifier's."""
    truth = _walk(51)
    store = _store(truth[:50])
    verifier = SubmapVerifier(CONFIG, store)
    pose = between(truth[20], truth[45])
    verifier.verify(20, 45, pose, 2.0)
    _add(store, ring_corridor(), 50, truth[50], np.linspace(-math.pi, math.pi, 361, endpoint=False))
    grown = verifier.verify(20, 45, pose, 2.0)
    assert (verifier.memo.hits, verifier.memo.misses) == (0, 2)
    assert grown == SubmapVerifier(CONFIG, store).verify(20, 45, pose, 2.0)
