"""The laser likelihood of each new scan under a particle's map, cached and shared by all particles (part of
:mod:`mapping.filter.shared_evidence`): what step 4 (:mod:`mapping.filter.weights`) multiplies the weights by.

The map is the scans of the ``weights.map_nodes`` earlier nodes nearest the new one (within ``map_radius``, not the
``exclude_recent`` newest) at the particle's estimates; particles whose estimates agree to the millimetre on these
nodes share the value.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mapping.config import SemmapConfig, WeightConfig
from mapping.filter.lru import Lru
from mapping.filter.node_store import NodeStore
from mapping.filter.weights import scan_log_likelihood
from mapping.geometry import transform_points

FloatArray = NDArray[np.float64]


def map_nodes(est: FloatArray, k: int, *, exclude: int, config: WeightConfig) -> NDArray[np.intp]:
    """The earlier nodes whose scans form node ``k``'s map at the estimates ``est``: the ``config.map_nodes``
    nearest node ``k`` within ``config.map_radius``, among those at least ``exclude`` nodes older (empty when none)."""
    last = k - exclude
    if last <= 0:
        return np.zeros(0, dtype=np.intp)
    d = np.hypot(*(est[:last, :2] - est[k, :2]).T)
    near = np.flatnonzero(d <= config.map_radius)
    return near[np.argsort(d[near], kind="stable")[: config.map_nodes]]


class ScanLikelihood:
    """Tempered log p(z_k | map) of node ``k``'s scan (:func:`mapping.filter.weights.scan_log_likelihood`)."""

    def __init__(self, config: SemmapConfig, store: NodeStore) -> None:
        self.config = config
        self.store = store
        self._likelihoods = Lru(256)

    def scan_log_likelihood(self, k: int, est: FloatArray) -> float:
        """Likelihood of node ``k``'s scan at its estimate against nearby earlier nodes (not the newest)."""
        cfg = self.config.weights
        near = map_nodes(est, k, exclude=cfg.exclude_recent, config=cfg)
        if near.size == 0:
            return 0.0
        key = (k, tuple(near.tolist()), np.round(est[near], 3).tobytes(), np.round(est[k], 3).tobytes())
        v = self._likelihoods.get(key)
        if v is None:
            nodes = self.store.nodes
            world = np.vstack([transform_points(est[n], nodes[n].points) for n in near])
            v = scan_log_likelihood(nodes[k].points, est[k], world, config=cfg)
            self._likelihoods.put(key, v)
        return float(v)

    def map_log_likelihood(self, est: FloatArray) -> float:
        """The whole map's laser log-likelihood at ``est``: Σ over every node of :meth:`scan_log_likelihood` (each
        scan against its own map rule), what the per-node weights would have summed to on these estimates."""
        return float(sum(self.scan_log_likelihood(k, est) for k in range(len(est))))
