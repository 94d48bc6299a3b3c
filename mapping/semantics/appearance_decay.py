"""Appearance looks whose correlation decays with distance inside a region (``semantics.appearance_correlation_length``).

A deviation from ICRA 2014 Fig. 4 / §IV-C.1, where every classifier factor a_n — l_n is independent given the node's
appearance, and a refinement of ``semantics.appearance_region_correlation`` ρ (docs/semantic-layer.md "Correlated
node appearance"), which counts all N_r looks of a region as pairwise correlated by ρ. Here the correlation of two
nodes' classifier outputs is ρ k(d) with the exponential kernel k(d) = exp(−d / ℓ) of their distance d: scans a
metre apart see the same furniture and are misread alike, scans of two rooms of one (under-segmented) region are
nearly independent. Each node's message is weighted by

    w_n = 1 / (1 + ρ Σ_{j ≠ n} k(‖x_n − x_j‖))

(the reciprocal of the node's correlated "look mass" in its region; ℓ → ∞ gives the region-wide
1 / (1 + (N − 1) ρ) of ``appearance_tempering`` for every node), and N_eff = Σ_n w_n is the region's effective
number of looks: a cluster of m nodes within ≪ ℓ of each other counts as m / (1 + (m − 1) ρ) ≤ 1/ρ looks, clusters
far apart add up. A position that is unknown (NaN) is treated as at distance 0 from every node (the region-wide ρ).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.distance import cdist

FloatArray = NDArray[np.float64]


def decayed_look_weights(positions: FloatArray, correlation: float, length: float) -> FloatArray:
    """w_n = 1 / (1 + ρ Σ_{j≠n} exp(−d_nj / ℓ)) for the nodes at ``positions`` (N, 2), metres; (N,).

    ``correlation`` ρ in (0, 1], ``length`` ℓ > 0 (metres). A row with a NaN coordinate is at distance 0 from all."""
    n = len(positions)
    if n <= 1:
        return np.ones(n)
    d = cdist(positions, positions)
    kernel = np.where(np.isnan(d), 1.0, np.exp(-np.nan_to_num(d, nan=0.0) / length))
    return 1.0 / (1.0 + correlation * (kernel.sum(axis=1) - 1.0))  # type: ignore[no-any-return]


def effective_looks(positions: FloatArray, correlation: float, length: float) -> float:
    """N_eff = Σ_n w_n (:func:`decayed_look_weights`): the region's effective number of independent looks."""
    return float(decayed_look_weights(positions, correlation, length).sum())
