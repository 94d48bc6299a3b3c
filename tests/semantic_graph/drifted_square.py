"""A 10 m square of 40 nodes on registered odometry that drifts in heading: the pose-graph world of the robust back
end's and the odometry calibration's tests."""

from __future__ import annotations

import math

import numpy as np

from mapping.config import PoseGraphConfig, SemanticsConfig
from mapping.filter.particle import Particle
from mapping.filter.pose_graph import PoseGraph
from mapping.filter.topology import Topology
from mapping.geometry import between, compose
from mapping.semantics.builtin import semantic_layer_factory

REGISTERED = np.array([0.012, 0.012, 0.006])  # a registered odometry edge: ICP's sigmas plus the floor (node_store)


def square() -> list[np.ndarray]:
    """40 nodes 1 m apart around a 10 m square, turning left at every tenth."""
    poses = [np.zeros(3)]
    for k in range(1, 40):
        poses.append(compose(poses[-1], np.array([1.0, 0.0, math.pi / 2 if k % 10 == 0 else 0.0])))
    return poses


def drifted_square(truth: list[np.ndarray], pose_graph: PoseGraphConfig, turn_per_m: float) -> Particle:
    """``truth`` on registered odometry that turns ``turn_per_m`` too much per metre, its edges with scan-match
    sigmas (6 mrad a step), in regions of ten nodes."""
    topo, poses = Topology(), PoseGraph(config=pose_graph)
    for k, pose in enumerate(truth):
        topo.add_node(k, topo.new_region() if k % 10 == 0 else None)
        if k == 0:
            poses.add_node(0, pose)
            continue
        rel = between(truth[k - 1], pose) + np.array([0.0, 0.0, turn_per_m])
        poses.add_node(k, compose(poses.initial[k - 1], rel), odometry_from=k - 1, relative=rel, sigmas=REGISTERED)
    poses.update()
    p = Particle(id=0, topology=topo, poses=poses, semantics=semantic_layer_factory(SemanticsConfig(layer="uniform"))())
    p.est = poses.estimate_array()
    return p
