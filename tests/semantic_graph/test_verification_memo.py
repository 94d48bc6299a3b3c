"""Submap verdicts remembered by the bytes of their inputs (:mod:`mapping.filter.verification_memo`): a pair
verified again after the tour grew, with the same submaps, match pose and window, reuses the verdict, which is the
one a fresh verifier computes; a submap that changed is verified afresh."""

from __future__ import annotations

import math
from dataclasses import replace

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


def _fifty_of_51() -> tuple[np.ndarray, NodeStore, SubmapVerifier]:
    """A 51-pose walk, a store of its first 50 nodes and a verifier on that store."""
    truth = _walk(51)
    store = _store(truth[:50])
    return truth, store, SubmapVerifier(CONFIG, store)


def _grow(store: NodeStore, truth: np.ndarray) -> None:
    """The walk's 51st node added to the store (the tour grew by one node)."""
    _add(store, ring_corridor(), 50, truth[50], np.linspace(-math.pi, math.pi, 361, endpoint=False))


def test_a_pair_verified_again_after_the_tour_grew_reuses_the_fresh_verdict() -> None:
    """Nodes 12 and 30 (submaps of ±10 nodes, both whole) verified at 50 nodes, then again at 51 (the verdict cache's
    node count differs): the memo takes the second, and it equals a fresh verifier's verdict at 51 nodes field for
    field."""
    truth, store, verifier = _fifty_of_51()
    pose = between(truth[12], truth[30]) + np.array([0.03, -0.02, 0.01])
    first = verifier.verify(12, 30, pose, 2.0)
    assert (verifier.memo.hits, verifier.memo.misses) == (0, 1)
    _grow(store, truth)
    again = verifier.verify(12, 30, pose, 2.0)
    assert (verifier.memo.hits, verifier.memo.misses) == (1, 1)
    fresh = SubmapVerifier(CONFIG, store).verify(12, 30, pose, 2.0)
    assert again == fresh == first and again.peak > 0.0


def test_a_submap_that_grew_is_verified_afresh() -> None:
    """The current node 45's submap is partial at 50 nodes (nodes 35-49) and grows by node 50: the same call at 51
    nodes is not taken from the memo, and it equals a fresh verifier's."""
    truth, store, verifier = _fifty_of_51()
    pose = between(truth[20], truth[45])
    verifier.verify(20, 45, pose, 2.0)
    _grow(store, truth)
    grown = verifier.verify(20, 45, pose, 2.0)
    assert (verifier.memo.hits, verifier.memo.misses) == (0, 2)
    assert grown == SubmapVerifier(CONFIG, store).verify(20, 45, pose, 2.0)


def test_the_ambiguity_peaks_asked_again_after_the_tour_grew_are_reused_and_fresh() -> None:
    """``SubmapVerifier.ambiguity`` (``closures.spatial_ambiguity_nodes``) of nodes 12 and 30 at 50 nodes, then at 51:
    the second is the landscape memo's, equal to a fresh verifier's; the verdict of the same call then reuses the
    landscape too (one computation for both tests)."""
    truth, store, verifier = _fifty_of_51()
    pose = between(truth[12], truth[30]) + np.array([0.03, -0.02, 0.01])
    first = verifier.ambiguity(12, 30, pose, 2.0)
    assert (verifier.landscapes.hits, verifier.landscapes.misses) == (0, 1)
    _grow(store, truth)
    again = verifier.ambiguity(12, 30, pose, 2.0)
    assert (verifier.landscapes.hits, verifier.landscapes.misses) == (1, 1)
    assert again == first == SubmapVerifier(CONFIG, store).ambiguity(12, 30, pose, 2.0) and first[0] > 0.0
    verdict = verifier.verify(12, 30, pose, 2.0)
    assert verifier.landscapes.hits == 2 and (verdict.peak, verdict.second) == first


def test_a_verifier_measuring_no_runs_gives_the_same_verdicts_without_the_empty_grids() -> None:
    """In the "share" conflict mode no test reads the contradicting runs: a verifier built with ``all_fields=False``
    (the mapper's) gives every other field of the full verifier's verdict, runs NaN, and builds no submap's
    ``empty`` grid (nor its distance transform)."""
    truth = _walk(50)
    store = _store(truth)
    full, lean = SubmapVerifier(CONFIG, store), SubmapVerifier(CONFIG, store, all_fields=False)
    for ref, cur, off in ((12, 30, (0.03, -0.02, 0.01)), (20, 45, (0.0, 0.0, 0.0)), (5, 40, (0.4, 0.1, -0.05))):
        pose = between(truth[ref], truth[cur]) + np.array(off)
        want, got = full.verify(ref, cur, pose, 2.0), lean.verify(ref, cur, pose, 2.0)
        assert math.isnan(got.run) and math.isnan(got.node_run) and not math.isnan(want.run)
        assert replace(got, run=want.run, node_run=want.node_run) == want
    assert all(sub._free is None or sub._free[2] is None for sub in lean._submaps.values())
