"""Heading consistency of a loop closure with the registered odometry chain, with a bound that grows with the path.

A converged region match asserts the pose of node ``b`` in node ``a``'s frame. The dead-reckoned chain of the
registered node-to-node edges (:class:`~mapping.filter.closure_verification.OdometryChain`) asserts one too; its
position drifts by metres over a long loop, but its heading drifts slowly: a scan-matched chain's heading error is
a random walk of a few degrees over a hundred metres. A look-alike corridor matched to its neighbour turned by 90°
(ACES's square of corridors) disagrees with the chain by ~90° whatever the path; a true revisit disagrees by a few
degrees. The test refuses a closure whose heading differs from the chain's between its two nodes by more than

    bound(d) = n · (σ0 + k · √d)

with ``d`` the chain's path length between the two nodes (metres), ``σ0`` the match's own heading error and ``k``
the chain's heading drift per √metre (a random walk's σ grows with the square root of the distance walked).

Deviations, and why (docs/semantic-graph.md, "Closure verification"): the ICRA 2014 paper accepts every converged
match. The full 3-DoF check against the chain (``closures.odometry_chi2``) admits a 90°-turned look-alike after a
long loop, because the chain's *position* covariance then admits anything; the heading alone stays informative.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from mapping.filter.closure_verification import OdometryChain
from mapping.geometry import angle_gap_deg, between


def heading_bound_deg(path_m: float, *, sigma0_deg: float, drift_deg_per_sqrt_m: float, sigmas: float) -> float:
    """Largest heading disagreement (degrees) a closure may have with the chain after ``path_m`` metres of path:
    ``sigmas · (sigma0_deg + drift_deg_per_sqrt_m · √path_m)``."""
    if path_m < 0.0:
        raise ValueError(f"path_m: must be >= 0, got {path_m}")
    return sigmas * (sigma0_deg + drift_deg_per_sqrt_m * math.sqrt(path_m))


def heading_difference_deg(measured: ArrayLike, chain_relative: ArrayLike) -> float:
    """``|θ_measured − θ_chain|`` in degrees, wrapped to [0, 180]: how far the closure's heading turns from the
    chain's for the same two nodes."""
    m, c = np.asarray(measured, dtype=float).reshape(3), np.asarray(chain_relative, dtype=float).reshape(3)
    return angle_gap_deg(float(m[2]), float(c[2]))


@dataclass(frozen=True)
class HeadingVerdict:
    """The heading test of one closure: its disagreement with the chain, the chain's path between its nodes and
    the bound there (degrees, metres, degrees); ``refused`` when the disagreement exceeds the bound."""

    disagreement_deg: float
    path_m: float
    bound_deg: float

    @property
    def refused(self) -> bool:
        return self.disagreement_deg > self.bound_deg


@dataclass
class HeadingCheck:
    """The heading test against one :class:`OdometryChain`, with the chain's cumulative path length (grown as the
    chain grows, so each test is O(1) once the chain is read)."""

    sigma0_deg: float
    drift_deg_per_sqrt_m: float
    sigmas: float
    _path: list[float] = field(default_factory=lambda: [0.0])

    def path_m(self, chain: OdometryChain, i: int, j: int) -> float:
        """Path length (metres) of ``chain`` between nodes ``i`` and ``j`` (either order): the sum of its steps'
        translations."""
        while len(self._path) < len(chain):
            k = len(self._path)
            step = between(chain.poses[k - 1], chain.poses[k])
            self._path.append(self._path[-1] + math.hypot(float(step[0]), float(step[1])))
        return abs(self._path[j] - self._path[i])

    def verdict(self, chain: OdometryChain, a: int, b: int, measurement: ArrayLike) -> HeadingVerdict:
        """The test of the closure placing node ``b`` at ``measurement`` (x, y, θ) in node ``a``'s frame."""
        odo, _ = chain.relative(a, b)
        path = self.path_m(chain, a, b)
        bound = heading_bound_deg(path, sigma0_deg=self.sigma0_deg, drift_deg_per_sqrt_m=self.drift_deg_per_sqrt_m,
                                  sigmas=self.sigmas)  # fmt: skip
        return HeadingVerdict(heading_difference_deg(measurement, odo), path, bound)
