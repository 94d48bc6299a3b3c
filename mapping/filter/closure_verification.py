"""Pairwise consistency of loop closures: which of a particle's region-edge constraints agree with each other.

The idea is Pairwise Consistency Maximisation (PCM; Mangelson et al., ICRA 2018, as used by MIT-SPARK's
Kimera-RPGO): two loop closures ``a1 → b1`` and ``a2 → b2`` are *consistent* when the cycle they close with
the odometry between their ends (``a1 → a2`` and ``b2 → b1``) is near the identity, measured by the squared
Mahalanobis norm of the cycle's error under the summed covariance of its four pieces. Closures that are right
agree with each other; a wrong one (a look-alike room, another stretch of the same corridor) agrees with
nothing but itself. The largest set of mutually consistent closures (a maximum clique of the consistency graph)
is kept; every other closure is refuted.

Deviations, and why (docs/semantic-graph.md, "Closure verification"):

* The ICRA 2014 paper accepts any edge whose scan match converges and trusts a clean metric back end; that is
  what lets one look-alike match bend a real building. PCM is the check the paper does not have.
* The cycle's odometry is the dead-reckoned chain of the mapper's node-to-node edges, whatever particle asks,
  with the *motion model's* sigmas (:func:`mapping.filter.pose_graph.odometry_sigmas`), not the registered edges'
  ICP information, which is over-confident along corridors and would call true closures inconsistent; and
  those sigmas are scaled (``closures.odometry_sigma_scale``), since real odometry drifts systematically (a
  wheel-radius or heading bias) far beyond the random walk the motion model describes.
* Each closure is first checked against dead reckoning alone (the cycle it closes with the odometry between
  its own ends), as Kimera-RPGO does before PCM: a single look-alike closure, which PCM alone would keep (a
  lone closure has nothing to disagree with), is refuted when the odometry since the place is still precise.
* The maximum clique is found greedily (each vertex seeds a clique grown by degree; the largest wins), as
  PCM's heuristic solver does, not exactly: the closure count per particle is small but grows with the tour.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mapping.config import PoseGraphConfig
from mapping.filter.pose_graph import odometry_sigmas
from mapping.geometry import between, compose, inverse

FloatArray = NDArray[np.float64]


def adjoint(pose: ArrayLike) -> FloatArray:
    """SE(2) adjoint of ``(x, y, θ)`` in gtsam's tangent order ``(x, y, θ)``: maps a right perturbation of
    ``pose``'s child into ``pose``'s own frame."""
    x, y, th = (float(v) for v in np.asarray(pose, dtype=float).reshape(3))
    c, s = math.cos(th), math.sin(th)
    return np.array([[c, -s, y], [s, c, -x], [0.0, 0.0, 1.0]])


def compose_with_covariance(pieces: list[tuple[FloatArray, FloatArray]]) -> tuple[FloatArray, FloatArray]:
    """The product ``X1 X2 … Xn`` of independent uncertain poses (right perturbations) and its first-order
    covariance ``Σ_i Ad(X_{i+1}…X_n)⁻¹ Σ_i Ad(…)⁻ᵀ``."""
    total = np.zeros(3)
    cov = np.zeros((3, 3))
    for pose, c in pieces:
        a = adjoint(inverse(pose))  # the earlier pieces' perturbations, carried past this one
        cov = a @ cov @ a.T + c
        total = compose(total, pose)
    return total, cov


def invert_with_covariance(pose: FloatArray, cov: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``X⁻¹`` and its covariance: ``(X Exp ξ)⁻¹ = X⁻¹ Exp(−Ad(X) ξ)``."""
    a = adjoint(pose)
    return inverse(pose), a @ cov @ a.T


@dataclass
class OdometryChain:
    """Dead reckoning of the node chain and the prefix sums that give any stretch's covariance in O(1).

    Node ``k``'s world pose ``T_k`` composes the relative motions of nodes 1..k; a perturbation of step ``k``
    moves ``T_j`` (j ≥ k) by ``Ad(T_j)⁻¹ Ad(T_k) ξ``, so the covariance of ``T_i⁻¹ T_j`` is
    ``Ad(T_j)⁻¹ (S_j − S_i) Ad(T_j)⁻ᵀ`` with ``S_k = Σ_{m≤k} Ad(T_m) Q_m Ad(T_m)ᵀ``.
    """

    config: PoseGraphConfig = field(default_factory=PoseGraphConfig)
    sigma_scale: float = 1.0  # the motion model's sigmas times this (they model noise, not systematic drift)
    poses: list[FloatArray] = field(default_factory=lambda: [np.zeros(3)])
    sums: list[FloatArray] = field(default_factory=lambda: [np.zeros((3, 3))])

    def __len__(self) -> int:
        return len(self.poses)

    def append(self, relative: ArrayLike, sigmas: ArrayLike | None = None) -> None:
        """Add the next node, ``relative`` to the last one (its noise: ``sigmas`` as given, else the motion model's
        sigmas times ``sigma_scale``)."""
        rel = np.asarray(relative, dtype=float).reshape(3)
        pose = compose(self.poses[-1], rel)
        s = self.sigma_scale * odometry_sigmas(rel, config=self.config) if sigmas is None else np.asarray(sigmas)
        q = np.diag(np.asarray(s, dtype=float).reshape(3) ** 2)
        a = adjoint(pose)
        self.poses.append(pose)
        self.sums.append(self.sums[-1] + a @ q @ a.T)

    def relative(self, i: int, j: int) -> tuple[FloatArray, FloatArray]:
        """``T_i⁻¹ T_j`` along the chain and its covariance (in ``j``'s frame; either order of i and j)."""
        if i <= j:
            a = np.linalg.inv(adjoint(self.poses[j]))
            return between(self.poses[i], self.poses[j]), a @ (self.sums[j] - self.sums[i]) @ a.T
        rel, cov = self.relative(j, i)
        return invert_with_covariance(rel, cov)


@dataclass(frozen=True)
class Closure:
    """A loop-closure constraint: the pose of node ``b`` in node ``a``'s frame, with its covariance."""

    a: int
    b: int
    measurement: FloatArray
    covariance: FloatArray


def cycle_chi2(chain: OdometryChain, c1: Closure, c2: Closure) -> float:
    """Squared Mahalanobis error of the cycle ``a1 →(c1) b1 →(odo) b2 →(c2⁻¹) a2 →(odo) a1``."""
    odo_b, cov_b = chain.relative(c1.b, c2.b)
    z2_inv, cov_z2 = invert_with_covariance(c2.measurement, c2.covariance)
    odo_a, cov_a = chain.relative(c2.a, c1.a)
    cycle, cov = compose_with_covariance(
        [(c1.measurement, c1.covariance), (odo_b, cov_b), (z2_inv, cov_z2), (odo_a, cov_a)]
    )
    e = cycle.copy()
    e[2] = math.atan2(math.sin(e[2]), math.cos(e[2]))
    return float(e @ np.linalg.solve(cov + 1e-9 * np.eye(3), e))


def odometry_chi2(chain: OdometryChain, c: Closure) -> float:
    """Squared Mahalanobis error of the cycle ``a →(c) b →(odo) a``: the closure against dead reckoning alone."""
    odo, cov_odo = chain.relative(c.b, c.a)
    cycle, cov = compose_with_covariance([(c.measurement, c.covariance), (odo, cov_odo)])
    e = cycle.copy()
    e[2] = math.atan2(math.sin(e[2]), math.cos(e[2]))
    return float(e @ np.linalg.solve(cov + 1e-9 * np.eye(3), e))


def odometry_refuted(chain: OdometryChain, closures: list[Closure], threshold: float) -> list[int]:
    """Indices of ``closures`` whose cycle with dead reckoning alone (:func:`odometry_chi2`) exceeds ``threshold``.

    The check of :meth:`ClosureVerifier.plausible` on its own, before a match becomes a constraint and with its own
    bound (``closures.odometry_chi2``) and the closure's covariance at the constraint floor (the ICP
    information makes PCM's χ² smaller, which let look-alikes at χ² 14-27 through). Fitted on the closure audit
    (benchmarks/mapping/closure_audit.py, Intel and ACES at seed 0): every right closure (0.3 m / 3°) below 11.3,
    wrong ones of short loops and 90°-turned look-alikes at 14-150; most wrong closures after long loops lie
    below 3 and are not caught (benchmarks/results/notes/issue18-loops.md)."""
    return [i for i, c in enumerate(closures) if odometry_chi2(chain, c) > threshold]


def max_clique(adjacency: NDArray[np.bool_]) -> list[int]:
    """A large clique of the symmetric boolean ``adjacency`` (diagonal True), greedily: every vertex, in index
    order, seeds a clique grown by its neighbours of highest degree first; the largest wins (ties: the earliest
    seed). Sorted indices."""
    n = len(adjacency)
    degree = adjacency.sum(axis=1)
    by_degree = np.argsort(-degree, kind="stable")
    best: list[int] = []
    for seed in range(n):
        if degree[seed] <= len(best):
            continue  # its clique cannot be larger
        clique = [seed]
        open_ = adjacency[seed].copy()
        open_[seed] = False
        for v in by_degree[open_[by_degree]].tolist():
            if open_[v]:
                clique.append(v)
                open_ &= adjacency[v]
                open_[v] = False
        if len(clique) > len(best):
            best = clique
    return sorted(best)


@dataclass
class ClosureVerifier:
    """PCM over the closures a particle holds, with the odometry chain and the pair verdicts shared by every
    particle (both depend only on the closures' nodes and measurements, not on the particle)."""

    threshold: float
    chain: OdometryChain
    _pairs: dict[tuple[bytes, bytes], bool] = field(default_factory=dict)

    @staticmethod
    def _key(c: Closure) -> bytes:
        return np.array([c.a, c.b], dtype=np.int64).tobytes() + c.measurement.tobytes()

    def consistent(self, c1: Closure, c2: Closure) -> bool:
        k1, k2 = self._key(c1), self._key(c2)
        key = (k1, k2) if k1 <= k2 else (k2, k1)
        verdict = self._pairs.get(key)
        if verdict is None:
            verdict = self._pairs[key] = cycle_chi2(self.chain, c1, c2) <= self.threshold
        return verdict

    def plausible(self, c: Closure) -> bool:
        """The closure agrees with dead reckoning alone (Kimera-RPGO's odometry check): after a short walk the
        odometry is precise enough to refute a look-alike, after a long loop its covariance admits the revisit."""
        key = (self._key(c), b"")
        verdict = self._pairs.get(key)
        if verdict is None:
            verdict = self._pairs[key] = odometry_chi2(self.chain, c) <= self.threshold
        return verdict

    def refuted(self, closures: list[Closure]) -> list[int]:
        """Indices of ``closures`` that fail :meth:`plausible` or lie outside the largest pairwise-consistent set
        of the others, in increasing order.

        A lone plausible closure is kept (nothing refutes it); among equally large consistent sets the one
        seeded by the earliest closure wins, so what arrived first is revised only by a larger agreeing set.
        """
        ok = [i for i, c in enumerate(closures) if self.plausible(c)]
        n = len(ok)
        m = np.eye(n, dtype=bool)
        for i in range(n):
            for j in range(i + 1, n):
                m[i, j] = m[j, i] = self.consistent(closures[ok[i]], closures[ok[j]])
        keep = {ok[i] for i in max_clique(m)}
        return [i for i in range(len(closures)) if i not in keep]
