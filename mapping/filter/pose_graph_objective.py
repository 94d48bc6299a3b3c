"""Objectives of a 2D pose graph at given poses, to compare back ends with published optima.

``se_sync_objective`` is Problem 1 of SE-Sync (Rosen et al., IJRR 2019, eq. 6 with the 2D weights of
``SESync_utils.cpp``):

    F(x) = Σ_ij κ_ij ‖R_j − R_i R̃_ij‖²_F + τ_ij ‖t_j − t_i − R_i t̃_ij‖²,
    κ_ij = I33,   τ_ij = 2 / trace((I_tt)⁻¹),  I_tt = the 2×2 translational block of the g2o information.

Its minimum is the "optimal objective" of SE-Sync's Table 1. ``g2o_chi2`` is g2o's χ² = Σ eᵀ Ω e with
``e = toVector(z̃⁻¹ (x_i⁻¹ x_j))`` (x, y, wrapped θ), which is what g2o and gtsam (up to gtsam's
tangent-space error and its factor ½) minimise; it is a different number.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from mapping.geometry import between, wrap_angle
from mapping.io.g2o import G2OGraph

FloatArray = NDArray[np.float64]


def _stack(graph: G2OGraph, poses: Mapping[int, FloatArray]) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    i = np.array([e.i for e in graph.edges])
    j = np.array([e.j for e in graph.edges])
    pi = np.array([poses[k] for k in i], dtype=float).reshape(-1, 3)
    pj = np.array([poses[k] for k in j], dtype=float).reshape(-1, 3)
    z = np.array([e.measurement for e in graph.edges], dtype=float).reshape(-1, 3)
    info = np.array([e.information for e in graph.edges], dtype=float).reshape(-1, 3, 3)
    return pi, pj, z, info


def se_sync_objective(graph: G2OGraph, poses: Mapping[int, FloatArray]) -> float:
    """SE-Sync's Problem 1 objective (module docstring) at ``poses`` ``{id: (x, y, θ)}``."""
    if not graph.edges:
        return 0.0
    pi, pj, z, info = _stack(graph, poses)
    kappa = info[:, 2, 2]
    tau = 2.0 / np.trace(np.linalg.inv(info[:, :2, :2]), axis1=1, axis2=2)
    # ‖R_j − R_i R̃‖²_F = ‖R(θ_j) − R(θ_i + θ̃)‖²_F = 4 (1 − cos(θ_j − θ_i − θ̃)) in 2D.
    rot = 4.0 * (1.0 - np.cos(pj[:, 2] - pi[:, 2] - z[:, 2]))
    c, s = np.cos(pi[:, 2]), np.sin(pi[:, 2])
    pred = pi[:, :2] + np.column_stack([c * z[:, 0] - s * z[:, 1], s * z[:, 0] + c * z[:, 1]])
    trans = np.sum((pj[:, :2] - pred) ** 2, axis=1)
    return float(np.sum(kappa * rot + tau * trans))


def g2o_chi2(graph: G2OGraph, poses: Mapping[int, FloatArray]) -> float:
    """g2o's χ² (module docstring) at ``poses``."""
    if not graph.edges:
        return 0.0
    pi, pj, z, info = _stack(graph, poses)
    e = between(z, between(pi, pj))
    e[:, 2] = wrap_angle(e[:, 2])
    return float(np.einsum("ni,nij,nj->", e, info, e))
