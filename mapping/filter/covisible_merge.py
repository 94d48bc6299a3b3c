"""Pieces of one walled space merge at the end of the tour (``merge.covisible_space``; beyond the paper).

Eq. 6 accepts cuts inside a room: in a furnished office the co-visibility similarity
(:mod:`mapping.filter.covisibility`) is broken by desks and cupboards, and the robot turning round between them
leaves a side of a few nodes whose normalised cut is low, so one room ends up in two to five regions (the real
Freiburg 079 scans: 15-21 accepted cuts inside rooms per tour). §IV-A.3 merges only what a converged scan match of
a revisit explains, so the pieces of one visit stay apart.

Two regions are one space when their nodes see each other about as often as the nodes of each see each other,
while a room and the corridor or room beside it see each other only through the door. Once, at the end of the tour
(:meth:`mapping.semantic_graph.SemanticGraphMapper.finish`, after the hall merges and before the peeked places
are split off), two regions merge when the robot's path goes from one to the other (consecutive nodes) and the
**co-visible share** of their node pairs, the mean similarity across them over the mean similarity within the less
coherent of the two, is at least ``merge.covisible_space``:

    c(A, B) = mean_{a∈A, b∈B} S_ab / min(mean_{a≠a'∈A} S_aa', mean_{b≠b'∈B} S_bb')

(``S`` the bisection's similarity, :meth:`mapping.filter.similarity.Similarity.overlap`; regions of one node have
no within-region similarity and are left alone). The pair of highest share merges first, the larger region keeping
its id, and the shares are read again, until no pair qualifies. The run up to the end (its proposals, matches and
draws) is the paper's; a merge moves no pose and only contracts the region graph.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mapping.config import SemmapConfig
from mapping.trace import RegionsMerged, Trace

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.filter.shared_evidence import SharedEvidence


def covisible_share(s_cross: np.ndarray, s_a: np.ndarray, s_b: np.ndarray) -> float:
    """The co-visible share ``c(A, B)`` (module docstring) from the similarity blocks ``s_cross`` ``(|A|, |B|)``,
    ``s_a`` ``(|A|, |A|)`` and ``s_b`` ``(|B|, |B|)`` (diagonals ignored); 0 when a region has fewer than two
    nodes or its nodes see none of each other."""
    within = []
    for s in (s_a, s_b):
        k = len(s)
        if k < 2:
            return 0.0
        within.append(float(s[~np.eye(k, dtype=bool)].mean()))
    coherence = min(within)
    if coherence <= 0.0:
        return 0.0
    return float(np.mean(s_cross)) / coherence


def similarity_block(p: Particle, a: list[int], b: list[int], *, evidence: SharedEvidence) -> np.ndarray:
    """The (len(a), len(b)) block of eq. 5's similarity S_ij between nodes ``a`` and ``b`` at ``p``'s estimates
    (1 on a node against itself)."""
    similarity = evidence.similarity
    s = [[similarity.overlap(i, j, p.est) if i != j else 1.0 for j in b] for i in a]
    return np.array(s, dtype=float).reshape(len(a), len(b))


def adjacent_pairs(region_of: list[int] | tuple[int, ...]) -> set[tuple[int, int]]:
    """The pairs of regions (smaller id first) the path goes between: consecutive nodes in different regions."""
    return {(min(a, b), max(a, b)) for a, b in zip(region_of, region_of[1:]) if a != b}


def merge_covisible(p: Particle, *, config: SemmapConfig, evidence: SharedEvidence, trace: Trace) -> int:
    """Merge the adjacent regions of ``p`` whose co-visible share reaches ``merge.covisible_space`` (module
    docstring), highest first, until none does. Returns the number of merges."""
    threshold = config.merge.covisible_space
    assert threshold is not None
    topo = p.topology

    def block(a: list[int], b: list[int]) -> np.ndarray:
        return similarity_block(p, a, b, evidence=evidence)

    within: dict[tuple[int, ...], np.ndarray] = {}

    def own(nodes: list[int]) -> np.ndarray:
        key = tuple(nodes)
        if key not in within:
            within[key] = block(nodes, nodes)
        return within[key]

    merged = 0
    while True:
        best: tuple[float, int, int] | None = None
        for a, b in sorted(adjacent_pairs(topo.region_of)):
            ma, mb = topo.members[a], topo.members[b]
            if len(ma) < 2 or len(mb) < 2:
                continue
            share = covisible_share(block(ma, mb), own(ma), own(mb))
            if share >= threshold and (best is None or share > best[0]):
                best = (share, a, b)
        if best is None:
            return merged
        _, a, b = best
        keep, absorb = sorted((a, b), key=lambda r: (-len(topo.members[r]), r))
        if trace:  # outside a proposal round: emitted before the merge, so observers see both regions
            trace.emit(RegionsMerged(particle=p.id, keep=keep, absorb=absorb, test="covisible_space"))
        topo.merge(keep, absorb)
        p.semantics.merge(keep, absorb)
        p.merges += 1
        merged += 1
