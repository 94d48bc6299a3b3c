"""The revisit term of a particle that agrees with a long closure it never drew (``weights.revisit_agreeing_chi2``,
off; beyond the paper, issue 18).

``weights.revisit_closures`` (:mod:`mapping.filter.revisit_weight`) adds to every particle's weight the tempered
likelihood of a long closure's later node b against the revisited place's scans (nodes a ± h) at the particle's own
estimates. A particle that holds the closure places b where its graph's solution puts it, with the match's pull;
one that never drew the proposal (eq. 7-11 are each particle's own draw) places b by its odometry and earlier
closures alone. When that estimate already agrees with the match within the match's own covariance, the two
particles' maps differ by less than the match can tell, yet the term can differ by several log-units (the place's
scans are sharp): the particle is demoted for the draw it did not make, not for its map. On a generated tour that
step (a large term for the few holders of one closure) left two lineages, one of which never drew the next loop's
proposal, and the loop was lost with the other (benchmarks/results/notes/issue18-loops.md, revgen1).

``closures.share_agreeing_chi2`` (:mod:`mapping.filter.closure_sharing`) answers it by adding the closure to the
agreeing particle's graph and topology; this module keeps the maps as they are and changes the weight only. For
each distinct long closure (a, b), a < b, of the step and each asserted pose z some particle still holds for it, a
particle whose estimate agrees with z (:func:`mapping.filter.closure_sharing.agreement_chi2` ≤ the option: the χ²
of z against its estimate under the match's covariance alone) scores

    max(ℓ(X), ℓ(X with node b at x_a ⊕ z_ab)),

ℓ the revisit term of :func:`~mapping.filter.revisit_weight.revisit_log_likelihood`, z_ab the pose of b in a's frame
the match asserts: the revisit as the particle's map would show it had it drawn the proposal, b moved alone (the
place's nodes stay at the particle's estimates, so a particle whose map of the place is wrong still scores low). A
particle that agrees with none of the poses scores ℓ(X) as before. Deviation from the paper's weight (also in
docs/semantic-graph.md, "The revisited place in the weight"): beyond REV's own, the scored estimate of node b may be
the match's placement rather than the particle's.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from mapping.config import WeightConfig
from mapping.filter.closure_sharing import agreement_chi2, closure_record
from mapping.filter.revisit_weight import distinct_closures, revisit_log_likelihood
from mapping.geometry import compose, inverse
from mapping.trace import RevisitWeighted, Trace

if TYPE_CHECKING:
    from mapping.filter.node_store import NodeStore
    from mapping.filter.particle import Particle
    from mapping.filter.pose_graph import FactorRecord

FloatArray = NDArray[np.float64]


def placed_later_node(est: FloatArray, rec: FactorRecord) -> FloatArray:
    """``est`` with the later node of closure ``rec`` moved to where the closure's asserted pose puts it from the
    earlier node (a copy)."""
    a, b = rec.keys
    out = est.copy()
    if a < b:
        out[b] = compose(est[a], rec.measurement)
    else:
        out[a] = compose(est[b], inverse(rec.measurement))
    return out


def closure_poses(
    particles: Sequence[Particle], accepted: Sequence[tuple[int, int, int, FloatArray]],
) -> dict[tuple[int, int], list[FactorRecord]]:
    """Per node pair (earlier, later) the constraints of ``accepted`` (holder slot, node a, node b, asserted pose)
    their holders still hold after the step."""
    out: dict[tuple[int, int], list[FactorRecord]] = {}
    for holder, a, b, pose in accepted:
        rec = closure_record(particles[holder], a, b, pose)
        if rec is not None:
            out.setdefault((min(a, b), max(a, b)), []).append(rec)
    return out


def weigh_revisits_agreeing(
    particles: Sequence[Particle], pairs: Sequence[tuple[int, int]],
    accepted: Sequence[tuple[int, int, int, FloatArray]], *, store: NodeStore, config: WeightConfig,
    threshold: float, trace: Trace,
) -> None:
    """:func:`mapping.filter.revisit_weight.weigh_revisits` where a particle agreeing with an asserted pose of the
    closure (χ² ≤ ``threshold``) scores the better of its own term and the term with the later node placed by that
    pose (``accepted``: the step's closures, holder slot, node a, node b, asserted pose)."""
    poses = closure_poses(particles, accepted)
    for a, b in distinct_closures(pairs):
        if b - a < config.revisit_min_gap:
            continue
        for p in particles:
            ll = revisit_log_likelihood(p.est, a, b, store=store, config=config)
            for rec in poses.get((a, b), ()):
                if agreement_chi2(p.est, rec) <= threshold:
                    placed = placed_later_node(p.est, rec)
                    ll = max(ll, revisit_log_likelihood(placed, a, b, store=store, config=config))
            p.log_weight += ll
            p.cumulative += ll
            if trace:
                trace.emit(RevisitWeighted(particle=p.id, ref_node=a, cur_node=b, log_likelihood=float(ll)))
