"""Step 4 of Algorithm 1, particle weights, and the resampling after the loop (ICRA 2014 §IV-D, done as in Walter
et al. 2013).

The weight update multiplies by the likelihood of the new scan z_t under the particle's map:
the endpoint ("likelihood field") model of Thrun et al. — each beam endpoint, placed at the
particle's estimate of the new node's pose, scores a Gaussian of its distance to the nearest
point of the current region's other scans (placed at their estimated poses), mixed with a
uniform term for unexplained beams. Beams of one scan are strongly correlated, so the summed
log-likelihood is scaled by a temperature (``WeightConfig.temperature``) — without it the
filter collapses to one particle after a few nodes. Scores are log-likelihood *ratios* against an
unmapped place, so "no earlier scan nearby" is neutral rather than the best possible score.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from mapping.config import ParticleConfig, WeightConfig
from mapping.geometry import transform_points
from mapping.trace import MapRescored, ParticleWeighted, Resampled, Trace

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.filter.shared_evidence import SharedEvidence

FloatArray = NDArray[np.float64]


def subsample(points: FloatArray, n: int) -> FloatArray:
    """``n`` evenly spaced rows of ``points`` (all of them when there are fewer)."""
    if len(points) <= n:
        return points
    idx = np.linspace(0, len(points) - 1, n).round().astype(int)
    return points[idx]


def scan_log_likelihood(
    scan_points: FloatArray,
    pose: ArrayLike,
    map_points: FloatArray,
    *,
    config: WeightConfig,
    tree: cKDTree | None = None,
) -> float:
    """Tempered log p(z_t | map): ``scan_points`` (m, 2) in the node frame at ``pose``; ``map_points`` (k, 2) in the world."""
    if len(map_points) == 0 or len(scan_points) == 0:
        return 0.0
    pts = transform_points(pose, subsample(scan_points, config.beams))
    if tree is None:
        tree = cKDTree(map_points)
    d, _ = tree.query(pts, distance_upper_bound=config.max_distance)
    d = np.minimum(d, config.max_distance)
    p = _beam_likelihood(d, config)
    # Relative to an unmapped place (every beam unexplained): a particle whose estimate has no earlier
    # scans nearby scores 0, not the best possible score, and aligned revisits score above it.
    p0 = _beam_likelihood(np.array([config.max_distance]), config)[0]
    return float(config.temperature * np.log(p / p0).sum())


def _beam_likelihood(d: FloatArray, config: WeightConfig) -> FloatArray:
    """Endpoint model: a Gaussian hit term mixed with a small uniform term for unexplained beams."""
    return config.z_hit * np.exp(-0.5 * (d / config.sigma) ** 2) + (1.0 - config.z_hit) * 0.01


def normalise_log_weights(log_w: ArrayLike) -> FloatArray:
    """Normalised weights from log-weights (log-sum-exp)."""
    lw = np.asarray(log_w, dtype=float)
    lw = lw - lw.max()
    w = np.exp(lw)
    return w / w.sum()


def effective_sample_size(weights: ArrayLike) -> float:
    """ESS = 1 / Σ w² of normalised weights."""
    w = np.asarray(weights, dtype=float)
    return float(1.0 / np.sum(w * w))


def systematic_resample(weights: ArrayLike, *, rng: np.random.Generator) -> NDArray[np.int64]:
    """Indices of the particles to keep (systematic resampling: one uniform draw, N evenly spaced pointers)."""
    w = np.asarray(weights, dtype=float)
    n = len(w)
    positions = (rng.random() + np.arange(n)) / n
    cumulative = np.cumsum(w)
    cumulative[-1] = 1.0
    return np.searchsorted(cumulative, positions, side="right").astype(np.int64).clip(0, n - 1)


def reweigh(p: Particle, k: int, *, evidence: SharedEvidence, trace: Trace) -> None:
    """Step 4: multiply ``p``'s weight by the likelihood of node ``k``'s scan under its map (log domain); the
    increment also adds to ``p.cumulative``, which picks the maximum-likelihood particle."""
    ll = evidence.likelihood.scan_log_likelihood(k, p.est)
    p.log_weight += ll
    p.cumulative += ll
    if trace:
        trace.emit(ParticleWeighted(particle=p.id, node=k, log_likelihood=float(ll)))


def map_scores(particles: list[Particle], *, evidence: SharedEvidence) -> list[float]:
    """Each particle's whole-map laser log-likelihood
    (:meth:`~mapping.filter.likelihood.ScanLikelihood.map_log_likelihood`); particles with the same estimates
    (resampled copies that have not diverged) are scored once."""
    seen: dict[bytes, float] = {}
    out = []
    for p in particles:
        key = np.round(p.est, 3).tobytes()
        if key not in seen:
            seen[key] = evidence.likelihood.map_log_likelihood(p.est)
        out.append(seen[key])
    return out


def rescore_after_finish(
    particles: list[Particle], before: list[float], *, evidence: SharedEvidence, trace: Trace
) -> None:
    """``weights.finish_rescore`` (beyond the paper): the finish round
    (:meth:`~mapping.semantic_graph.SemanticGraphMapper.finish`) proposes edges with no new scan to weigh, so the
    closures it accepts never reach the weight and the particles of one lineage tie for the ML pick. Each particle
    gains the change of its whole map's laser likelihood over the round, ``after − before`` (``before`` from
    :func:`map_scores` at the start of the round): a particle whose closures aligned its revisits scores their scans
    better, one whose closures bent the map scores worse, one that accepted nothing gains 0."""
    after = map_scores(particles, evidence=evidence)
    for p, b, a in zip(particles, before, after):
        p.log_weight += a - b
        p.cumulative += a - b
        if trace:
            trace.emit(MapRescored(particle=p.id, before=float(b), after=float(a)))


def normalise_and_resample(
    particles: list[Particle], *, config: ParticleConfig, rng: np.random.Generator, trace: Trace
) -> tuple[list[Particle] | None, float]:
    """Normalise the weights; resample (systematic) when the effective sample size falls below
    ``resample_ess_fraction`` of the count. Returns the new particles (None when not resampled: the weights are
    then normalised in place) and the effective sample size before resampling.

    A particle drawn once carries on as itself, each further draw is a copy (holding its parent's pose graph with
    ``share_pose_graphs``, copy on write: :func:`mapping.filter.closures.own_poses`); each slot's particle takes the
    slot's id and the weight 1/n."""
    w = normalise_log_weights([p.log_weight for p in particles])
    ess = effective_sample_size(w)
    n = len(particles)
    if ess >= config.resample_ess_fraction * n:
        lw = np.log(w)
        for p, v in zip(particles, lw):
            p.log_weight = float(v)
        return None, ess
    picks = systematic_resample(w, rng=rng)
    if trace:
        trace.emit(Resampled(parents=tuple(picks.tolist()), ess=float(ess)))
    used: set[int] = set()
    new: list[Particle] = []
    for slot, i in enumerate(picks.tolist()):
        src = particles[i]
        child = src.copy(new_id=slot, share_poses=config.share_pose_graphs) if i in used else src
        used.add(i)
        child.id = slot
        child.log_weight = -np.log(n)
        new.append(child)
    return new, ess
