"""Beyond the paper (issue 18, items 3-4): a robust back end over a particle's loop closures, and the closures'
likelihood in the particle weight.

After a proposal round added region-edge constraints and iSAM2 re-solved (step 2), the particle's closures are
checked against its whole pose graph (``robust_backend.method = "gnc"``):

* **Robust solve.** When some closure's squared Mahalanobis error (without the Huber kernel) exceeds
  ``robust_backend.chi2`` at iSAM2's estimate, the whole graph is solved by graduated non-convexity
  (:meth:`~mapping.filter.pose_graph.PoseGraph.gnc_weights`: truncated least squares, odometry and the prior known
  inliers). A closure with GNC weight below ½ is rejected: it leaves the pose graph, and an *old* one also takes
  its region edge out of the topology unless a kept closure joins the same two regions (removed, not only
  down-weighted: the particle's G no longer holds it). When no closure exceeds the bound the truncated least
  squares optimum is the one iSAM2 holds (every closure inside its bound), so the solve is skipped. iSAM2 stays the
  per-particle solver: the rejected factors are removed from it and it relinearises.
* **Closure likelihood in the weight.** Each closure of the round adds
  ``robust_backend.likelihood_scale · −(min(χ², chi2) − 3) / 2`` to the particle's log-weight, χ² its squared error
  under the re-solved graph, 3 its expectation for a correct closure; a rejected closure (old or new) scores the
  bound. A particle that took an inconsistent closure loses up to ``(chi2 − 3) / 2`` (6.6 at 16.3) for it;
  one whose closures fit scores about 0, as a particle that proposed none. With calibrated odometry
  (``pose_graph.odometry_heading_sigma_scale``) the term enters with the default back end too (no robust solve):
  χ² is then taken on odometry factors whose information holds over a loop, so a true loop after drift scores near
  0 and a look-alike near the bound; on the registered information both score near the bound, which is why the
  term waits for the calibration there.

Deviations (docs/semantic-graph.md, "Robust back end"): the paper weights by the laser likelihood only (as Walter
et al.) and trusts a clean metric back end. The closure term is the truncated-least-squares cost of the
measurement, shifted by its expectation so that closing a loop is neither rewarded nor punished by itself; it is
not tempered (one closure is one 3-dof measurement, not 60 correlated beams). A merge an old rejected closure
caused is not undone.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeVar

import numpy as np

from mapping.config import SemmapConfig
from mapping.filter.metric import update_after_closures
from mapping.filter.particle import Particle
from mapping.trace import ClosuresRevised, RejectedClosure, Trace

T = TypeVar("T")
CLOSURE_DOF = 3  # a Pose2 constraint: the expected χ² of a correct closure


def closure_log_likelihood(chi2: float, bound: float) -> float:
    """The weight term of one closure: −(min(χ², bound) − 3) / 2 (unscaled)."""
    return -0.5 * (min(chi2, bound) - CLOSURE_DOF)


def applies(config: SemmapConfig) -> bool:
    """Whether :func:`revise` runs after a round: with the GNC back end, or with calibrated odometry
    (``pose_graph.odometry_heading_sigma_scale``), under which the closure likelihood enters the weight with the
    default iSAM2 back end too."""
    return config.robust_backend.method != "none" or config.pose_graph.odometry_heading_sigma_scale is not None


def revise(p: Particle, accepted: Sequence[T], config: SemmapConfig, trace: Trace | None = None) -> list[T]:
    """Robust check of ``p``'s closures after a round whose kept closures ``accepted`` are the pose graph's last
    constraints, in order (module docstring). Returns the part of ``accepted`` the robust solve keeps; ``trace``
    hears of every solve (:class:`~mapping.trace.ClosuresRevised`)."""
    cfg = config.robust_backend
    graph = p.poses
    bound = cfg.chi2
    positions = [i for i, r in enumerate(graph.factors) if r.kind == "constraint"]
    if not positions or not accepted:
        return list(accepted)
    first_new = positions[len(positions) - len(accepted)]
    rejected: list[int] = []
    chi2 = {i: graph.chi2(i) for i in positions}
    solved = cfg.method == "gnc" and max(chi2.values()) > bound
    if solved:
        weights = graph.gnc_weights(bound, odometry_sigma_scale=cfg.odometry_sigma_scale)
        rejected = sorted(i for i, w in weights.items() if w < 0.5)
        if trace:
            records = graph.factors
            trace.emit(ClosuresRevised(particle=p.id, kept=len(positions) - len(rejected), rejected=tuple(
                RejectedClosure(a=records[i].keys[0], b=records[i].keys[1],
                                measurement=tuple(float(v) for v in records[i].measurement),
                                information=tuple(float(v) for v in np.ravel(records[i].information)),
                                chi2=chi2[i], weight=weights[i], old=i < first_new)
                for i in rejected)))  # fmt: skip
    if rejected:
        region = p.topology.region_of
        records = graph.factors
        kept_pairs = {frozenset((region[records[i].keys[0]], region[records[i].keys[1]]))
                      for i in positions if i not in rejected}  # fmt: skip
        for i in reversed(rejected):
            ra, rb = (region[k] for k in records[i].keys)
            if i < first_new and frozenset((ra, rb)) not in kept_pairs:
                p.topology.accepted.discard((min(ra, rb), max(ra, rb)))
            graph.remove(i)
        update_after_closures(p)
        p.closures_refuted += len(rejected)
    gone = {i - first_new for i in rejected if i >= first_new}
    kept = [a for k, a in enumerate(accepted) if k not in gone]
    if cfg.likelihood_scale > 0.0:
        now = [i for i, r in enumerate(graph.factors) if r.kind == "constraint"]
        new_kept = now[len(now) - len(kept):] if kept else []
        ll = sum(closure_log_likelihood(graph.chi2(i), bound) for i in new_kept)
        ll += len(rejected) * closure_log_likelihood(bound, bound)
        ll *= cfg.likelihood_scale
        p.log_weight += ll
        p.cumulative += ll
    return kept
