"""The heading bound of appearance proposals against a particle's own estimate, growing with the chain its closures
leave open between the two nodes — the path since its last closure, on a revisit
(``place_recognition.heading_sigma0_deg``).

An appearance match (:mod:`mapping.filter.place_recognition`) gives the heading of the query node in the matched
node's frame, and the region match refines it. ``place_recognition.max_heading_gap_deg`` compares the descriptor's
heading with the dead-reckoned chain, whose heading drifts without bound (Intel: right closures 47-59° off the
chain). A particle's pose graph is pulled back onto its map at each closure it accepted, and its heading drifts as
the chain's does only along the stretches of chain no closure spans. So this test compares a converged appearance
match's heading with the particle's estimate of the two nodes' relative heading and refuses the match when they
differ by more than (:func:`mapping.filter.heading_check.heading_bound_deg`, the form of
``closures.heading_sigma0_deg``)

    bound = n · (σ0 + k · √d + k_r · √ρ)

with ``d`` the chain's path (metres) and ``ρ`` its accumulated turn (degrees, the sum of ``|Δθ|`` of its steps) left
between the two nodes through the particle's graph: the least stretch of chain between them when each of the
particle's closures joins its two nodes at no cost (:meth:`ChainTravel.through`). For a revisit of the part of the
map the particle last closed onto, ``d`` is the path since its last closure (plus the way from that closure's
older end to the matched node); with no closure it is the chain's path between the two nodes, and the test is
``closures.heading_sigma0_deg``'s on the particle's estimate.

Deviations, and why (docs/semantic-graph.md, "Place recognition"): the ICRA 2014 paper has no appearance proposals.
ACES's straight corridors fit themselves turned by 180° scan by scan, so the submap chain and ambiguity tests pass
such look-alikes (14 ← 161, 186 ← 270); their heading is 164-176° off the registered chain, a right revisit's a few
degrees off the particle's estimate (up to 29° on Intel after 53 m of chain left open; the issue-18 notes).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mapping.filter.heading_check import heading_bound_deg
from mapping.filter.particle import Particle
from mapping.geometry import angle_gap_deg

FloatArray = NDArray[np.float64]


def estimate_heading_gap_deg(est: ArrayLike, ref: int, cur: int, yaw: float) -> float:
    """Degrees between ``yaw`` (node ``cur``'s heading in node ``ref``'s frame, as a match asserts it) and the
    estimate's relative heading of the two nodes ``est[cur, 2] − est[ref, 2]``, wrapped to [0, 180]."""
    e = np.asarray(est, dtype=float)
    return angle_gap_deg(yaw, float(e[cur, 2] - e[ref, 2]))


@dataclass
class ChainTravel:
    """Cumulative path (metres) and turn (degrees, ``Σ|Δθ|``) along the registered node chain, grown as nodes
    arrive."""

    _path: list[float] = field(default_factory=lambda: [0.0])
    _turn: list[float] = field(default_factory=lambda: [0.0])

    def catch_up(self, count: int, relative: Callable[[int], ArrayLike]) -> None:
        """Extend to ``count`` nodes; ``relative(k)`` is node k's pose in node k−1's frame."""
        while len(self._path) < count:
            r = np.asarray(relative(len(self._path)), dtype=float)
            self._path.append(self._path[-1] + math.hypot(float(r[0]), float(r[1])))
            self._turn.append(self._turn[-1] + abs(math.degrees(math.atan2(math.sin(r[2]), math.cos(r[2])))))

    def through(self, closures: list[tuple[int, int]], a: int, b: int) -> tuple[float, float]:
        """Path (m) and turn (deg) between nodes ``a`` and ``b`` through a particle's graph: the least chain stretch
        left between them when each closure ``(i, j)`` joins its two nodes at no cost (a shortest path over the
        closures' ends on the chain, each metric on its own). With no closure it is the chain's between them."""
        return (_graph_distance(self._path, closures, a, b), _graph_distance(self._turn, closures, a, b))


def closure_pairs(p: Particle) -> list[tuple[int, int]]:
    """The node pairs of ``p``'s region-edge constraints."""
    return [(int(r.keys[0]), int(r.keys[1])) for r in p.poses.factors if r.kind == "constraint"]


def _graph_distance(cum: list[float], closures: list[tuple[int, int]], a: int, b: int) -> float:
    """Shortest distance from node ``a`` to ``b`` where the chain between nodes ``i < j`` costs ``cum[j] − cum[i]``
    and each closure costs nothing (Dijkstra over the closures' ends, the chain joining neighbours in chain order)."""
    points = sorted({a, b, *(n for pair in closures for n in pair)})
    at = {n: k for k, n in enumerate(points)}
    links: list[list[tuple[int, float]]] = [[] for _ in points]
    for k in range(len(points) - 1):
        w = cum[points[k + 1]] - cum[points[k]]
        links[k].append((k + 1, w))
        links[k + 1].append((k, w))
    for i, j in closures:
        links[at[i]].append((at[j], 0.0))
        links[at[j]].append((at[i], 0.0))
    best = [math.inf] * len(points)
    best[at[a]] = 0.0
    heap = [(0.0, at[a])]
    while heap:
        d, k = heapq.heappop(heap)
        if k == at[b]:
            return d
        if d > best[k]:
            continue
        for q, w in links[k]:
            if d + w < best[q]:
                best[q] = d + w
                heapq.heappush(heap, (d + w, q))
    return best[at[b]]


@dataclass(frozen=True)
class PlaceHeadingVerdict:
    """One appearance match against one particle: its heading gap to the estimate, the path and turn left between
    its two nodes through the particle's graph and the bound there."""

    gap_deg: float
    path_m: float
    turn_deg: float
    bound_deg: float

    @property
    def refused(self) -> bool:
        return self.gap_deg > self.bound_deg


@dataclass(frozen=True)
class PlaceHeadingBound:
    """The bound's constants: ``sigmas · (sigma0_deg + drift_deg_per_sqrt_m · √d + drift_deg_per_sqrt_deg · √ρ)``."""

    sigma0_deg: float
    drift_deg_per_sqrt_m: float
    drift_deg_per_sqrt_deg: float
    sigmas: float

    def bound_deg(self, path_m: float, turn_deg: float) -> float:
        base = heading_bound_deg(path_m, sigma0_deg=self.sigma0_deg, drift_deg_per_sqrt_m=self.drift_deg_per_sqrt_m,
                                 sigmas=self.sigmas)  # fmt: skip
        return base + self.sigmas * self.drift_deg_per_sqrt_deg * math.sqrt(max(turn_deg, 0.0))

    def verdict(self, est: ArrayLike, closures: list[tuple[int, int]], travel: ChainTravel, ref: int, cur: int,
                yaw: float) -> PlaceHeadingVerdict:
        """The test of the match placing node ``cur`` at heading ``yaw`` in node ``ref``'s frame, for a particle
        with estimate ``est`` and closures ``closures`` (:func:`closure_pairs`)."""
        path, turn = travel.through(closures, ref, cur)
        gap = estimate_heading_gap_deg(est, ref, cur, yaw)
        return PlaceHeadingVerdict(gap, path, turn, self.bound_deg(path, turn))
