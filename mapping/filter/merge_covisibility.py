"""``merge.edge_covisible``: a step-1c merge of two regions that do not see each other is refused (beyond the paper).

§IV-A.3 merges R_i into a region connected to it by an accepted edge when a share of the smaller region's laser
points lies near the larger's after the scan match (:func:`mapping.filter.merge.explains`). A corridor's cloud
holds what its nodes saw through every open door along it, so the points of a room the robot has just entered are
explained by the corridor's cloud, and a revisit edge between a room node and a corridor node merges the room into
the corridor (the real Freiburg 079 scans with the door-stay cut: whole offices end in the corridor's region). The
nodes of two such regions barely see each other, while pieces of one room or corridor merged by the same test see
each other far more often (the measurements are in the issue-19 notes, Session 21 fr079seg).

With ``edge_covisible`` set, a step-1c merge (``accepted_edge`` or ``adjacent``) also needs the co-visible share
of the two regions' nodes, the measure of ``merge.covisible_space``
(:func:`mapping.filter.covisible_merge.covisible_share`, eq. 5's similarity as eq. 6 reads it),

    c(A, B) = mean_{a∈A, b∈B} S_ab / min(mean_{a≠a'∈A} S_aa', mean_{b≠b'∈B} S_bb'),

to be at least ``edge_covisible``: a merge eq. 6's own similarity says is two places (the two regions barely see
each other) is not made. A region of one node has no within-region similarity and is not gated. Deviation from
§IV-A.3 (docs/semantic-graph.md "A merge needs the two regions to see each other").
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mapping.filter.covisible_merge import covisible_share, similarity_block
from mapping.filter.regions import bisect

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.filter.shared_evidence import SharedEvidence


def region_covisibility(p: Particle, a: list[int], b: list[int], *, evidence: SharedEvidence) -> float | None:
    """The co-visible share ``c(A, B)`` of regions ``a`` and ``b`` (node lists) at ``p``'s estimates (module
    docstring); None when either has fewer than two nodes."""
    if len(a) < 2 or len(b) < 2:
        return None
    return covisible_share(*(similarity_block(p, x, y, evidence=evidence) for x, y in ((a, b), (a, a), (b, b))))


def sees_each_other(p: Particle, a: list[int], b: list[int], *, threshold: float, evidence: SharedEvidence) -> bool:
    """Whether a step-1c merge of regions ``a`` and ``b`` passes ``merge.edge_covisible`` (``threshold``): their
    co-visible share reaches it, or one of them has a single node."""
    share = region_covisibility(p, a, b, evidence=evidence)
    return share is None or share >= threshold


def places(p: Particle, nodes: list[int], *, evidence: SharedEvidence) -> list[list[int]]:
    """The two sides of the region of ``nodes`` at its best normalised cut (eq. 5's similarity at ``p``'s estimates,
    the bisection eq. 6 weighs), or the whole region when a side would hold fewer than two nodes."""
    if len(nodes) < 4:
        return [list(nodes)]
    cut = bisect(similarity_block(p, nodes, nodes, evidence=evidence))
    sides = [[nodes[k] for k in np.flatnonzero(side)] for side in (cut.labels, ~cut.labels)]
    return sides if min(len(x) for x in sides) >= 2 else [list(nodes)]
