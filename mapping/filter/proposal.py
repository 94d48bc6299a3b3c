"""Step 1 of Algorithm 1, its first part: the intermediate graph G_t^- (ICRA 2014 §IV-A).

"We augment G_{t-1} to reflect the robot's motion by adding a node n_t to the topology and an edge to the previous
node n_{t-1} [...] The new node is assigned to the current region." The node's odometry edge (the relative pose
from node k-1, registered by a scan match of the two nodes' scans when ``nodes.register_consecutive``) is the
same for every particle and computed once (:class:`~mapping.filter.node_store.NodeStore`); here each particle
adds the node to its topology, its semantic layer and its pose graph.

The rest of the proposal follows in the mapper's loop: region allocation (1a, :mod:`mapping.filter.regions`),
region edges (1b, :mod:`mapping.filter.edges` and :mod:`mapping.filter.closures`) and merges (1c,
:mod:`mapping.filter.merge`).
"""

from __future__ import annotations

import numpy as np

from mapping.config import SemmapConfig
from mapping.filter.metric import append_estimate
from mapping.filter.particle import Particle
from mapping.filter.shared_evidence import SharedEvidence
from mapping.geometry import compose


def add_node(p: Particle, k: int, *, region: int | None, config: SemmapConfig, evidence: SharedEvidence) -> int:
    """Add node ``k`` to ``region`` (default: the current region) and to the pose graph; returns its region.

    Particles sharing a pose graph (copy on write, ``ParticleConfig.share_pose_graphs``) add the odometry node
    once: the first of them to get here."""
    joined = p.topology.add_node(k, region)
    p.semantics.add_node(k, joined)
    if k == 0:
        p.poses.add_node(0, np.zeros(3))
        p.poses.update()
    elif k not in p.poses:
        rel, sigmas = evidence.store.odometry_edge(k)
        p.poses.add_node(k, compose(p.est[k - 1], rel), odometry_from=k - 1, relative=rel, sigmas=sigmas)
        if not config.pose_graph.batch_odometry:
            p.poses.update()
    append_estimate(p, k, config)
    return joined
