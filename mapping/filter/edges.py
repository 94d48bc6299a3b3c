"""Edge proposals between regions: the spatial-semantic prior of ICRA 2014 §IV-A.2 (eq. 7-11).

When a region R_i is created, an edge to every other region R_j (not the current one) is
sampled independently (eq. 7a) with probability p_x · p_s (eq. 7b):

* p_x (eq. 8-9): the expectation of 1/(1 + γ d²) over the distance d between the two regions'
  mean nodes, with d approximated by a folded Gaussian (the paper's choice). Its mean is the
  distance of the estimated mean-node positions; its variance is that of the difference
  projected on the line between them. We take the difference's covariance as Σ_i + Σ_j from
  the two nodes' marginals (ignoring their cross-covariance): a documented over-estimate that
  avoids a joint-marginal query per candidate.
* p_s (eq. 10-11): with a uniform saliency prior θ, Σ_{Λ} p(Λ_i = Λ) p(Λ_j = Λ) normalised as
  the cosine similarity of the two label distributions (uniform distributions give 1).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

# Gauss-Hermite nodes for E[f(X)], X ~ N(mu, s²): E = Σ w_k f(mu + √2 s x_k) / √π.
_GH_X, _GH_W = np.polynomial.hermite.hermgauss(16)


def spatial_prior(mean_i: ArrayLike, mean_j: ArrayLike, cov_ij: ArrayLike, *, gamma: float) -> float:
    """p_x of eq. 8-9: E[1/(1+γ d²)] with d = |N(μ_d, σ_d²)| (folded Gaussian).

    ``mean_i``/``mean_j`` are the mean nodes' (x, y); ``cov_ij`` the (2, 2) covariance of their difference.
    """
    delta = np.asarray(mean_i, dtype=float)[:2] - np.asarray(mean_j, dtype=float)[:2]
    mu = float(np.hypot(*delta))
    cov = np.asarray(cov_ij, dtype=float)[:2, :2]
    if mu > 1e-9:
        u = delta / mu
        var = float(u @ cov @ u)
    else:
        var = float(np.trace(cov) / 2.0)
    s = float(np.sqrt(max(var, 0.0)))
    d = np.abs(mu + np.sqrt(2.0) * s * _GH_X)  # folding: the sign of d is lost
    return float(np.sum(_GH_W / (1.0 + gamma * d * d)) / np.sqrt(np.pi))


def semantic_prior(labels_i: ArrayLike, labels_j: ArrayLike) -> float:
    """p_s of eq. 10-11 with a uniform label saliency: cosine similarity of the label distributions."""
    a = np.asarray(labels_i, dtype=float)
    b = np.asarray(labels_j, dtype=float)
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na == 0.0 or nb == 0.0:
        return 0.0
    return float(np.clip(a @ b / (na * nb), 0.0, 1.0))


def sample_edges(
    probabilities: dict[int, float], *, rng: np.random.Generator, max_edges: int
) -> list[int]:
    """Sample each candidate independently (eq. 7a); keep at most ``max_edges``, most probable first."""
    order = sorted(probabilities, key=lambda r: (-probabilities[r], r))
    draws = rng.random(len(order))
    chosen = [r for r, u in zip(order, draws) if u < probabilities[r]]
    return chosen[:max_edges]
