"""Particle weights and resampling (ICRA 2014 §IV-D, done as in Walter et al. 2013).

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

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from mapping.config import WeightConfig
from mapping.geometry import transform_points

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
