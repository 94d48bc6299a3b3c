"""Step 2 of Algorithm 1: the Gaussian over the node poses X given the topology (ICRA 2014 §IV-B, eq. 12).

Each particle's X is its iSAM2 graph (:class:`~mapping.filter.pose_graph.PoseGraph`); ``Particle.est`` caches its
mean of every node, ``(n, 3)``, which every other step reads. The graph is advanced when the node enters it
(step 1, :mod:`mapping.filter.proposal`) and again, with a few extra relinearisations, after a proposal round
added loop-closure constraints (:mod:`mapping.filter.closures`).
"""

from __future__ import annotations

import numpy as np

from mapping.config import SemmapConfig
from mapping.filter.particle import Particle


def refresh_estimates(p: Particle) -> None:
    """Read every node's mean from the particle's pose graph into ``p.est``."""
    p.est = p.poses.estimate_array()


def update_after_closures(p: Particle) -> None:
    """Metric update after loop closures: a few extra iSAM2 relinearisations, then the estimates."""
    p.poses.update(iterations=3)
    refresh_estimates(p)


def append_estimate(p: Particle, k: int, config: SemmapConfig) -> None:
    """Extend ``p.est`` by node ``k`` (all of it re-read every ``pose_graph.refresh_every`` nodes)."""
    if k % config.pose_graph.refresh_every == 0 or len(p.est) != k:
        refresh_estimates(p)
        return
    if config.pose_graph.batch_odometry:
        # The odometry prediction compose(est[k-1], rel), the node's initial value: what iSAM2 returns for a
        # chain extension, without the update (the buffer is handed over when the graph is next read).
        p.est = np.vstack([p.est, p.poses.initial[k]])
        return
    p.est = np.vstack([p.est, p.poses.latest_estimate(k)])
