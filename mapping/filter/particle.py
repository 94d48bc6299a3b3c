"""One particle P = {G, X, S, w} of the Rao-Blackwellized filter (ICRA 2014 eq. 4)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mapping.filter.pose_graph import FactorRecord, PoseGraph
from mapping.filter.topology import Topology
from mapping.semantic_layer import SemanticLayer

FloatArray = NDArray[np.float64]


@dataclass
class Particle:
    """A topology sample G, its analytic pose distribution X (iSAM2), its semantic layer S and its weight.

    ``log_weight`` is the filter weight since the last resampling (log domain); ``cumulative`` the
    sum of every log-likelihood increment along the particle's lineage, which picks the exported
    maximum-likelihood particle (the contract: not the post-resampling weight, which is uniform).
    ``est`` caches the iSAM2 mean of every node, ``(n, 3)``, refreshed by the mapper.
    """

    id: int
    topology: Topology
    poses: PoseGraph
    semantics: SemanticLayer
    log_weight: float = 0.0
    cumulative: float = 0.0
    est: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    edges_tried: int = 0
    edges_accepted: int = 0
    merges: int = 0
    closures_refuted: int = 0  # region-edge constraints removed again by closure verification
    #: utterance key → the factors the latest utterance's re-grounding displaced (a withdraw puts them back)
    displaced: dict[str, tuple] = field(default_factory=dict)  # type: ignore[type-arg]
    #: closures.readmit_revisit_nodes: the region-edge constraints PCM took out, candidates to re-enter the graph
    withheld: tuple[FactorRecord, ...] = ()

    def copy(self, *, new_id: int, share_poses: bool = False) -> Particle:
        """An independent deep copy (iSAM2 through its copy constructor; ``copy.deepcopy`` cannot copy it).

        With ``share_poses`` the copy holds the parent's very :class:`PoseGraph` object: the mapper then treats it
        as copy on write (:func:`mapping.filter.closures.own_poses` before any change only one of them makes).
        """
        return Particle(
            id=new_id,
            topology=self.topology.copy(),
            poses=self.poses if share_poses else self.poses.copy(),
            semantics=self.semantics.copy(),
            log_weight=self.log_weight,
            cumulative=self.cumulative,
            est=self.est.copy(),
            edges_tried=self.edges_tried,
            edges_accepted=self.edges_accepted,
            merges=self.merges,
            closures_refuted=self.closures_refuted,
            displaced=dict(self.displaced),
            withheld=self.withheld,
        )
