"""A long closure one particle accepted is proposed to the particles that already agree with it, which verify it
in a round of their own (``closures.share_proposals_chi2``, off; beyond the paper, issue 18).

``closures.share_agreeing_chi2`` (:mod:`mapping.filter.closure_sharing`) hands the holder's constraint and a region
edge to every particle whose estimate agrees with the match. On the simulated tours that repaired the tour it was
made for and cost others their compactness (S_c): the receiving particle takes the edge but not the merge of step
1c, so with the weight's revisit term now alike for holders and receivers the resampling keeps particles that hold
the loop as two regions where the holders merged them (benchmarks/results/notes/issue18-loops.md, share22).

Here the shared evidence is the proposal only: that the two places are one is worth a scan match. After every
particle's steps 1-4 for a node, and after the finish round's proposal rounds, each closure (a, b), a < b, some
particle accepted in the step that spans at least ``weights.revisit_min_gap`` nodes is offered to every particle
whose graph holds no closure of that node pair, whose regions of a and b are neither one region nor already
neighbours, and whose estimate agrees with the asserted pose (:func:`mapping.filter.closure_sharing.agreement_chi2`
≤ the option, the match's covariance alone). Such a particle runs the edge R(b)–R(a) as a proposal round of its own
(:func:`shared_round`): its own scan match from its own estimate, anchored at a and b, in the window of the two nodes'
covariance (as the spatial prior's proposals are, eq. 8-9), then the same checks as any spatial proposal (the submap
and ambiguity tests, PCM, at the finish the graph test), its own constraint and region edge, and the merge test of
step 1c. Deviation from the paper (also in docs/semantic-graph.md, "Sharing a long closure's proposal"): the round's
edge is not drawn from eq. 7-11 but taken from another particle's accepted closure.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from mapping.config import SearchWindowConfig
from mapping.filter.closure_sharing import agreement_chi2, long_closure_offers
from mapping.filter.edges import EdgeRound, search_window, summed_cov
from mapping.trace import EdgesProposed, Trace

if TYPE_CHECKING:
    from mapping.filter.particle import Particle

FloatArray = NDArray[np.float64]


def shared_offers(
    particles: Sequence[Particle], accepted: Sequence[tuple[int, int, int, FloatArray]], *, threshold: float,
    min_gap: int,
) -> list[tuple[int, int, int, int, float]]:
    """The offers of ``accepted`` (holder slot, node a, node b, asserted pose): (particle slot, holder slot, earlier
    node, later node, χ²) for each long closure and each other particle that holds none of its node pair
    (:func:`~mapping.filter.closure_sharing.long_closure_offers`), whose regions of the two nodes are neither one nor
    neighbours, and whose estimate agrees (χ² ≤ ``threshold``)."""
    out: list[tuple[int, int, int, int, float]] = []
    for holder, lo, hi, rec, i in long_closure_offers(particles, accepted, min_gap):
        p = particles[i]
        ri, rj = p.topology.region_of[hi], p.topology.region_of[lo]
        if ri == rj or rj in p.topology.neighbours(ri):
            continue
        chi2 = agreement_chi2(p.est, rec)
        if chi2 <= threshold:
            out.append((i, holder, lo, hi, chi2))
    return out


def shared_round(p: Particle, lo: int, hi: int, *, window: SearchWindowConfig, at_finish: bool,
                 trace: Trace) -> EdgeRound:
    """The proposal round of ``p`` from the later node's region to the earlier node's, anchored at the two nodes, in
    the window of their covariance (an :class:`~mapping.trace.EdgesProposed` with the one candidate to ``trace``)."""
    topo = p.topology
    ri, rj = topo.region_of[hi], topo.region_of[lo]
    if trace:
        trace.emit(EdgesProposed(particle=p.id, region=ri, excluded=-1, candidates=((rj, 1.0),), drawn=(rj,),
                                 sampled=(rj,), merge=True, at_finish=at_finish))  # fmt: skip
    return EdgeRound(ri, -1, topo.mean_node(ri, p.est), frozenset(topo.neighbours(ri)), [rj], {rj: (hi, lo)},
                     {rj: search_window(summed_cov(p, hi, lo), window)}, {}, {rj: "spatial"})  # fmt: skip
