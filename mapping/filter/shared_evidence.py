"""Evidence every particle shares, by what it holds.

Particles differ in topology and in their pose graphs, but much of the per-node work depends only on the data:
a node's scan and its odometry edge, the similarity of two nodes and the bisection of a given node set, a region
match from a given initial guess, a scan's likelihood at given poses. Computing these once and sharing them keeps
the cost of N particles far below N times the cost of one.

=================  ===========================================================  ==============================
part               holds                                                        read by
=================  ===========================================================  ==============================
``store``          nodes, their scans and odometry edges, every posed scan      steps 1, 1b (places), export
                   (:class:`~mapping.filter.node_store.NodeStore`)
``similarity``     node similarities, bisections of node sets                   step 1a, the merge gate
                   (:class:`~mapping.filter.similarity.Similarity`)
``matching``       region clouds and scan matches                               steps 1b, 1c
                   (:class:`~mapping.filter.region_matching.RegionMatcher`)
``likelihood``     scan likelihoods under a particle's map                      step 4
                   (:class:`~mapping.filter.likelihood.ScanLikelihood`)
``refused_places`` appearance proposals refused (place_recognition.remember_     step 1b (places)
                   refusals; :class:`~mapping.filter.place_memory.RefusedPlaces`)
=================  ===========================================================  ==============================
"""

from __future__ import annotations

from mapping.config import SemmapConfig
from mapping.filter.likelihood import ScanLikelihood
from mapping.filter.node_store import NodeStore
from mapping.filter.nodes import Node, PosedScan
from mapping.filter.place_memory import RefusedPlaces
from mapping.filter.region_matching import RegionMatcher
from mapping.filter.similarity import Similarity


class SharedEvidence:
    """The parts of the shared evidence of one mapper; :meth:`add_node` and :meth:`add_posed_scan` feed the
    parts that keep per-node data."""

    def __init__(self, config: SemmapConfig) -> None:
        self.config = config
        self.store = NodeStore(config)
        self.similarity = Similarity(config, self.store)
        self.matching = RegionMatcher(config, self.store)
        self.likelihood = ScanLikelihood(config, self.store)
        self.refused_places = RefusedPlaces()  # place_recognition.remember_refusals

    @property
    def nodes(self) -> list[Node]:
        return self.store.nodes

    def add_node(self, node: Node) -> None:
        self.store.add_node(node)

    def add_posed_scan(self, posed: PosedScan) -> None:
        """Every scan of the tour (after its node): the trajectory export's record and, with
        ``regions.similarity = "area"``, its node's sensed area."""
        self.similarity.add_posed_scan(posed)
        self.store.add_posed_scan(posed)
