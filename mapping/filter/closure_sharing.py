"""A long closure one particle accepted joins the graphs of the particles that already agree with it
(``closures.share_agreeing_chi2``, off; beyond the paper, issue 18).

ICRA 2014 §IV-A.2: each particle samples its own region edges from the spatial-semantic prior (eq. 7-11) and keeps
those whose scans match. The match itself — node b's pose in node a's frame from the two scans — is evidence every
particle shares; only the proposal that led to it is the particle's own draw. So a right long closure can end up in
a minority of particles that the weight then loses on other grounds, while the majority never drew the proposal:
the map keeps the place twice and the topology misses the loop (on a generated tour a lineage the laser term had
already dropped accepted the right closure, while the surviving lineage placed the two nodes as the match does but
never proposed the edge; measured in benchmarks/results/notes/issue18-loops.md, revgen1).

With the option, after every particle's steps 1-4 for a node (not in the finish round), each closure (a, b) some
particle accepted in the step that spans at least ``weights.revisit_min_gap`` nodes is offered to every other
particle whose pose graph holds no closure of that node pair: it takes the holder's constraint (the same asserted pose,
information and kernel) and the region edge between its own regions of a and b when its estimate already agrees with
the match,

    χ² = e^T Σ_z^-1 e ≤ ``closures.share_agreeing_chi2``,   e = (x, y, θ) of (T̂_a⁻¹ T̂_b)⁻¹ z, θ wrapped,

with Σ_z the match's covariance alone (:func:`mapping.filter.finish_consistency.graph_chi2` with no graph
covariance): a particle whose graph has not tied the two passes keeps a large relative covariance between them, and a
test under it would hand a look-alike (a corridor slid along itself) to every particle; without it, only a particle
that already places b where the match does takes the closure, which then adds the topology's edge and barely moves
its estimate. Deviations from the paper (also in docs/semantic-graph.md, "Sharing a long closure"): the edge is not
the particle's own draw from eq. 7-11; the shared constraint is not put to the particle's PCM test (its estimate,
the solution of its graph, already agrees with it); it is not merged (step 1c) — the region edge only.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from mapping.filter.closures import own_poses
from mapping.filter.finish_consistency import graph_chi2
from mapping.filter.metric import update_after_closures
from mapping.trace import ClosureShared, Trace

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.filter.pose_graph import FactorRecord

FloatArray = NDArray[np.float64]


def holds_pair(p: Particle, a: int, b: int) -> bool:
    """Whether ``p``'s pose graph holds a closure between nodes ``a`` and ``b`` (either way round)."""
    pair = {a, b}
    return any(r.kind == "constraint" and set(r.keys) == pair for r in p.poses.factors)


def closure_record(p: Particle, a: int, b: int, pose: FloatArray) -> FactorRecord | None:
    """The constraint of ``p``'s pose graph from node ``a`` to node ``b`` asserting ``pose`` (None: not held, e.g.
    refuted later in the step)."""
    for r in reversed(p.poses.factors):
        if r.kind == "constraint" and r.keys == (a, b) and np.allclose(r.measurement, pose, rtol=0.0, atol=1e-9):
            return r
    return None


def agreement_chi2(est: FloatArray, rec: FactorRecord) -> float:
    """χ² of the constraint ``rec``'s asserted pose against the estimate ``est`` under the match's covariance alone."""
    a, b = rec.keys
    return graph_chi2(est, a, b, rec.measurement, np.zeros((3, 3)), np.linalg.inv(rec.information))


def long_closure_offers(
    particles: Sequence[Particle], accepted: Sequence[tuple[int, int, int, FloatArray]], min_gap: int,
) -> Iterator[tuple[int, int, int, FactorRecord, int]]:
    """The offers of ``accepted`` (holder slot, node a, node b, asserted pose): (holder slot, earlier node, later
    node, the holder's constraint, particle slot) for each closure spanning at least ``min_gap`` nodes, once per node
    pair, that the holder still holds, and each other particle whose graph holds none of the pair. Lazy: a particle
    that took an earlier offer of the pair is checked again when its turn comes."""
    offered: set[tuple[int, int]] = set()
    for holder, a, b, pose in accepted:
        lo, hi = min(a, b), max(a, b)
        if hi - lo < min_gap or (lo, hi) in offered:
            continue
        offered.add((lo, hi))
        rec = closure_record(particles[holder], a, b, pose)
        if rec is None:
            continue
        for i, p in enumerate(particles):
            if i != holder and not holds_pair(p, a, b):
                yield holder, lo, hi, rec, i


def share_closures(
    particles: Sequence[Particle], accepted: Sequence[tuple[int, int, int, FloatArray]], *, threshold: float,
    min_gap: int, trace: Trace | None = None,
) -> list[tuple[int, int, int]]:
    """Offer each long closure of ``accepted`` (holder slot, node a, node b, asserted pose) to the particles that
    hold none of its node pair (:func:`long_closure_offers`); one whose estimate agrees (:func:`agreement_chi2` ≤
    ``threshold``) takes the constraint and its region edge (a :class:`~mapping.trace.ClosureShared` to ``trace``).
    Returns (particle slot, a, b) of each closure taken."""
    taken: list[tuple[int, int, int]] = []
    changed: set[int] = set()
    for holder, _, _, rec, i in long_closure_offers(particles, accepted, min_gap):
        p = particles[i]
        chi2 = agreement_chi2(p.est, rec)
        if chi2 > threshold:
            continue
        a, b = rec.keys
        own_poses(p, particles)
        p.poses.add_constraint(a, b, rec.measurement, information=rec.information, huber=rec.huber)
        region = p.topology.region_of
        p.topology.accept_edge(region[a], region[b])
        changed.add(i)
        taken.append((i, a, b))
        if trace:
            trace.emit(ClosureShared(particle=i, holder=holder, ref_node=a, cur_node=b, chi2=chi2))
    for i in sorted(changed):
        update_after_closures(particles[i])
    return taken
