"""The final local refinement (``pose_graph.finish_local_radius``): on ray-cast scans of a room driven twice round
a loop with wheel odometry that turns 0.6° per metre too much, the second pass ends 0.15 m off the first;
matching every node to its nearest earlier nodes at the estimate and re-solving ties the passes together."""

from __future__ import annotations

import numpy as np

from mapping.config import NodeConfig, PoseGraphConfig, SemanticsConfig, SemmapConfig
from mapping.events import ScanEvent
from mapping.filter.final_refine import refine
from mapping.filter.metric import refresh_estimates
from mapping.filter.node_store import NodeStore
from mapping.filter.nodes import Node
from mapping.filter.particle import Particle
from mapping.filter.pose_graph import PoseGraph
from mapping.filter.topology import Topology
from mapping.geometry import between, compose
from mapping.semantics.builtin import semantic_layer_factory

_SCAN = ScanEvent(t=0.0, angle_min=0.0, angle_increment=0.01, range_min=0.0, range_max=10.0, ranges=[1.0])
_BIAS = np.deg2rad(0.6)  # rad of heading the wheels add per metre travelled


def _particle(room, rng, config: SemmapConfig) -> tuple[Particle, NodeStore, list[np.ndarray]]:
    """Two laps of a 1.5 m circle about the room's middle, a node every 0.5 m; the store's edges are the biased
    wheel odometry (no consecutive match) and the particle's graph is that chain alone. Returns the true poses."""
    store = NodeStore(config)
    radius, centre, n = 1.5, np.array([4.0, 3.0]), 38
    poses = PoseGraph(config=config.pose_graph)
    truth: list[np.ndarray] = []
    odom = np.zeros(3)
    for i in range(2 * n + 1):
        a = 2 * np.pi * i / n
        pose = np.array([*(centre + radius * np.array([np.cos(a), np.sin(a)])), a + np.pi / 2])
        if truth:
            step = between(truth[-1], pose)
            odom = compose(odom, step + [0.0, 0.0, _BIAS * np.hypot(step[0], step[1])])
        else:
            odom = pose.copy()
        truth.append(pose)
        store.add_node(Node(id=i, t=float(i), odom=odom, points=room.cast(pose, rng=rng), scan=_SCAN))
        if i == 0:
            poses.add_node(0, odom)
        else:
            rel, sigmas = store.odometry_edge(i)
            poses.add_node(i, compose(poses.initial[i - 1], rel), odometry_from=i - 1, relative=rel, sigmas=sigmas)
    p = Particle(id=0, topology=Topology(), poses=poses, semantics=semantic_layer_factory(SemanticsConfig(layer="uniform"))())
    refresh_estimates(p)
    return p, store, truth


def _revisit_error(p: Particle, truth: list[np.ndarray]) -> float:
    """Worst position error (m) of a second-lap node relative to the first-lap node at the same place."""
    n = (len(truth) - 1) // 2
    return max(float(np.hypot(*(between(p.est[k - n], p.est[k]) - between(truth[k - n], truth[k]))[:2]))
               for k in range(n, 2 * n + 1))


def test_the_final_refinement_ties_the_second_pass_to_the_first(room, rng):
    config = SemmapConfig(nodes=NodeConfig(register_consecutive=False),
                          pose_graph=PoseGraphConfig(finish_local_radius=1.0))
    p, store, truth = _particle(room, rng, config)
    before = _revisit_error(p, truth)
    added = refine(p, store, config)
    after = _revisit_error(p, truth)
    assert before > 0.1  # the drift over one lap of 9.4 m (0.146)
    assert added >= 38  # every second-lap node found its first-lap twin
    assert after < 0.02  # (0.004)
    assert all(r.kind != "constraint" for r in p.poses.factors)  # not region edges: no closure count changes


def test_a_graph_shared_with_resampled_copies_is_left_as_it_was(room, rng):
    config = SemmapConfig(nodes=NodeConfig(register_consecutive=False),
                          pose_graph=PoseGraphConfig(finish_local_radius=1.0))
    p, store, _ = _particle(room, rng, config)
    shared, count = p.poses, len(p.poses.factors)
    refine(p, store, config)
    assert p.poses is not shared and len(shared.factors) == count
