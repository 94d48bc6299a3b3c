"""The finish round's matches against the particle's own graph (``closures.finish_graph_chi2``, off; beyond the
paper, issue 18).

The end-of-tour round (:meth:`~mapping.semantic_graph.SemanticGraphMapper.finish`) proposes every region's edges once
more on a map that the tour's closures already hold together. PCM (:mod:`mapping.filter.closure_verification`,
``closures.pcm_chi2``) tests a new closure only against each other closure of the particle, one at a time, around
a cycle of two closures and two stretches of *dead-reckoned* odometry: after a long walk those stretches are metres
uncertain, so a look-alike metres along a corridor from the truth, its heading right, agrees with every closure it
is paired with, and the revisit term (``weights.revisit_closures``) then rewards it as it rewards a true loop
(benchmarks/results/notes/issue18-loops.md, "the finish round against the graph").

The particle's pose graph is the cycle PCM leaves out: all its closures together tie the two nodes of a new match,
and its joint marginal says how well. With the option, each converged match of the finish round is tested before
it becomes a constraint: the squared Mahalanobis distance of the asserted pose z of node b in node a's frame from
the particle's estimate T̂_a⁻¹ T̂_b,

    χ² = e^T (Σ_ab + Σ_z)^-1 e,   e = (x, y, θ) of (T̂_a⁻¹ T̂_b)⁻¹ z, θ wrapped (as PCM's cycle error),

with Σ_ab the iSAM2 relative covariance of the two nodes (:meth:`~mapping.filter.pose_graph.PoseGraph.
relative_covariances`, b's frame) and Σ_z the match's (:func:`~mapping.filter.closures.edge_information`). A match
above ``finish_graph_chi2`` is refused: it never enters the pose graph or the topology (no region edge, no merge),
so the revisit term never weighs it. A right revisit of a place the particle's graph has not tied to the first pass
keeps a large Σ_ab and passes. This is the residual test of ``closures.residual_chi2`` taken *before* the closure
bends the graph (after it, the re-solved graph has spread the error), and only where the tour is over.
Deviation from the paper (§IV-A.2 accepts every converged match): stated in docs/semantic-graph.md, "The finish
round against the particle's graph".
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from mapping.geometry import between, wrap_angle

FloatArray = NDArray[np.float64]


def body_frame(cov_map: FloatArray, heading: float) -> FloatArray:
    """A relative covariance whose (x, y) block is in the map frame (as
    :meth:`~mapping.filter.pose_graph.PoseGraph.relative_covariance` returns it) back in the frame of the node at
    ``heading``."""
    c, s = math.cos(heading), math.sin(heading)
    rot = np.eye(3)
    rot[:2, :2] = [[c, s], [-s, c]]
    return rot @ cov_map @ rot.T


def graph_chi2(est: FloatArray, a: int, b: int, z: FloatArray, cov_ab_map: FloatArray, cov_z: FloatArray) -> float:
    """Squared Mahalanobis distance of the asserted relative pose ``z`` (node b in node a's frame) from the estimate
    ``est`` (``(N, 3)``) under the graph's relative covariance ``cov_ab_map`` (map-frame (x, y) block) plus the
    match's ``cov_z``."""
    e = np.asarray(between(between(est[a], est[b]), np.asarray(z, dtype=float)), dtype=float)
    e[2] = wrap_angle(float(e[2]))
    cov = body_frame(cov_ab_map, float(est[b][2])) + cov_z
    return float(e @ np.linalg.solve(cov, e))


def graph_refuted(est: FloatArray, pairs: Sequence[tuple[int, int]], poses: Sequence[FloatArray],
                  covariances: Sequence[FloatArray], relative: Sequence[FloatArray],
                  threshold: float) -> list[tuple[int, float]]:
    """(index, χ²) of each match (nodes ``pairs[k]``, asserted pose ``poses[k]``, covariance ``covariances[k]``)
    whose :func:`graph_chi2` against ``est`` and the graph's ``relative`` covariances exceeds ``threshold``."""
    out = []
    for k, ((a, b), z, cz, cab) in enumerate(zip(pairs, poses, covariances, relative)):
        chi2 = graph_chi2(est, a, b, z, cab, cz)
        if chi2 > threshold:
            out.append((k, chi2))
    return out
