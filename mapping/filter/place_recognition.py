"""Place recognition for revisits at any distance: a rotation-invariant polar descriptor of a node's local
submap, looked up in a nearest-neighbour index.

The descriptor is Scan Context (Kim and Kim, IROS 2018) for a planar laser: the points of a local submap (the
node's scan and those of its neighbours along the odometry chain, in the node's frame) fall into a polar grid of
``rings`` × ``sectors`` cells, each cell 1 if it holds a point. Its *ring key*, the share of occupied cells per
ring, does not change when the robot turns on the spot, so revisits facing any way are near neighbours in a
cKDTree of ring keys; a candidate is then scored by the full descriptor, best over the circular column shifts,
which also gives the heading between the two nodes.

Deviations, and why (docs/semantic-graph.md, "Place recognition"):

* The ICRA 2014 paper proposes region edges from the spatial prior of eq. 8-9 only, which presumes the pose
  estimate is good enough for the true revisit to lie near; after a long loop on real odometry it is not (MIT
  CSAIL). These candidates come from appearance instead and are verified like any other proposed edge.
* Scan Context is built for a 360° lidar. A 180° laser sees half the sectors; the submap of neighbouring scans
  (``submap_nodes`` either side, posed by the mapper's odometry chain) fills most of the circle. A node's
  descriptor is therefore final only once its last neighbour exists, and is indexed from then on.
* Look-alike places (two identical rooms) are exactly what a descriptor cannot tell apart: a candidate is only a
  proposal; the scan match and the closure verification (:mod:`mapping.filter.closure_verification`) decide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from mapping.geometry import angle_gap_deg, between, compose, transform_points

FloatArray = NDArray[np.float64]


def scan_context(points: ArrayLike, *, rings: int = 20, sectors: int = 60, max_range: float = 10.0) -> FloatArray:
    """The ``(rings, sectors)`` binary polar occupancy of ``(N, 2)`` points around the origin; sector 0 starts at
    angle −π, ring 0 at the origin; points beyond ``max_range`` are left out."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    r = np.hypot(pts[:, 0], pts[:, 1])
    keep = r < max_range
    ri = np.minimum((r[keep] / max_range * rings).astype(np.int64), rings - 1)
    si = np.floor((np.arctan2(pts[keep, 1], pts[keep, 0]) + math.pi) / (2 * math.pi) * sectors).astype(np.int64)
    desc = np.zeros((rings, sectors))
    desc[ri, np.clip(si, 0, sectors - 1)] = 1.0
    return desc


def ring_key(desc: FloatArray) -> FloatArray:
    """Share of occupied cells per ring: invariant to a rotation of the scan (a circular shift of the columns)."""
    return desc.mean(axis=1)


def descriptor_distance(a: FloatArray, b: FloatArray) -> tuple[float, float]:
    """Scan Context distance of ``a`` and ``b`` and the heading ``ψ`` that aligns them: the mean over columns
    occupied in both of ``1 − cos`` of the columns, at the best circular shift. ``ψ`` is the heading of ``a``'s
    frame in ``b``'s (a point at bearing α for ``a`` is at α + ψ for ``b``). Distance 1 when nothing overlaps.

    Binary descriptors (those of :func:`scan_context`) take :func:`_binary_descriptor_distance`, every shift's
    column products at once, which gives the same bits; others the per-shift loop
    (:func:`_descriptor_distance_loop`)."""
    if a.shape == b.shape and _is_binary(a) and _is_binary(b):
        return _binary_descriptor_distance(a, b)
    return _descriptor_distance_loop(a, b)


def _is_binary(desc: FloatArray) -> bool:
    return bool(((desc == 0.0) | (desc == 1.0)).all())


def _binary_descriptor_distance(a: FloatArray, b: FloatArray) -> tuple[float, float]:
    """:func:`_descriptor_distance_loop` of 0/1 descriptors, bit for bit. The column products of every shift s,
    Σ_r a[r, c] b[r, c + s], are sums of ones and zeros, exact in any order, so one product ``aᵀ b`` gives them all;
    a column's norm (√ of its count) is the same whichever shift moved it; only the sum of ``1 − cos`` over the
    shared columns depends on the order of addition, and it is taken per shift from the same values in the same
    order as the loop's (numpy's pairwise sum of a contiguous vector of the same length), every shift in one
    compiled loop (:func:`mapping.filter.descriptor_kernel.best_shift`)."""
    sectors = a.shape[1]
    cols = np.arange(sectors)
    shifted = (cols[None, :] + cols[:, None]) % sectors  # shifted[s, c] = c + s (mod sectors)
    na = np.linalg.norm(a, axis=0)
    nbs = np.linalg.norm(b, axis=0)[shifted]  # nbs[s, c]: column c's norm of b rolled by −s
    dots = (a.T @ b)[cols[None, :], shifted]  # dots[s, c] = Σ_r a[r, c] b[r, c + s]
    from mapping.filter.descriptor_kernel import best_shift as kernel  # numba only in processes that look places up

    best, best_shift = kernel(np.ascontiguousarray(dots), na, np.ascontiguousarray(nbs))
    yaw = best_shift * 2.0 * math.pi / sectors
    return best, math.atan2(math.sin(yaw), math.cos(yaw))


def _descriptor_distance_loop(a: FloatArray, b: FloatArray) -> tuple[float, float]:
    """:func:`descriptor_distance` shift by shift (the straightforward computation; any descriptor)."""
    sectors = a.shape[1]
    na = np.linalg.norm(a, axis=0)
    best, best_shift = 1.0, 0
    for s in range(sectors):
        bs = np.roll(b, -s, axis=1)  # bs[:, c] = b[:, c + s]
        nb = np.linalg.norm(bs, axis=0)
        both = (na > 0) & (nb > 0)
        if not both.any():
            continue
        cos = (a[:, both] * bs[:, both]).sum(axis=0) / (na[both] * nb[both])
        # Columns seen by only one of the two count as disagreement: two scans of different places rarely
        # leave the same sectors empty.
        d = (float((1.0 - cos).sum()) + float(((na > 0) ^ (nb > 0)).sum())) / float(((na > 0) | (nb > 0)).sum())
        if d < best:
            best, best_shift = d, s
    yaw = best_shift * 2.0 * math.pi / sectors
    return best, math.atan2(math.sin(yaw), math.cos(yaw))


@dataclass(frozen=True)
class PlaceMatch:
    """Node ``node`` looks like the query node: descriptor ``distance``, the query's heading ``yaw`` in its frame."""

    node: int
    distance: float
    yaw: float


@dataclass
class PlaceIndex:
    """Descriptors of the tour's nodes and a cKDTree of their ring keys (rebuilt when it has grown by a quarter;
    nodes added since are compared directly)."""

    rings: int = 20
    sectors: int = 60
    max_range: float = 10.0
    submap_nodes: int = 3
    descriptors: dict[int, FloatArray] = field(default_factory=dict)
    _keys: list[FloatArray] = field(default_factory=list)
    _ids: list[int] = field(default_factory=list)
    _tree: cKDTree | None = None
    _tree_size: int = 0

    def describe(self, node: int, poses: ArrayLike, scans: list[FloatArray]) -> FloatArray:
        """The descriptor of ``node``'s submap: the scans of nodes ``node ± submap_nodes`` (those that exist),
        posed by ``poses`` ``(n, 3)`` and expressed in ``node``'s frame."""
        est = np.asarray(poses, dtype=float)
        lo, hi = max(0, node - self.submap_nodes), min(len(scans) - 1, node + self.submap_nodes)
        rel = between(est[node], est[lo : hi + 1])
        pts = np.vstack([transform_points(r, scans[k]) for r, k in zip(rel, range(lo, hi + 1))])
        return scan_context(pts, rings=self.rings, sectors=self.sectors, max_range=self.max_range)

    def add(self, node: int, desc: FloatArray) -> None:
        self.descriptors[node] = desc
        self._keys.append(ring_key(desc))
        self._ids.append(node)

    def query(self, desc: FloatArray, *, k: int, exclude: set[int] | None = None, before: int | None = None
              ) -> list[PlaceMatch]:
        """The ``k`` indexed nodes (not in ``exclude``, ids below ``before``) nearest ``desc`` by ring key, scored by
        :func:`descriptor_distance`, best first."""
        if not self._ids:
            return []
        if self._tree is None or len(self._ids) > 1.25 * self._tree_size:
            self._tree = cKDTree(np.array(self._keys))
            self._tree_size = len(self._ids)
        key = ring_key(desc)
        want = min(self._tree_size, 4 * k + 8)
        _, idx = self._tree.query(key, k=want)
        pool = {self._ids[int(i)] for i in np.atleast_1d(idx) if int(i) < self._tree_size}
        pool |= set(self._ids[self._tree_size :])
        pool = {n for n in pool if (before is None or n < before) and (exclude is None or n not in exclude)}
        near = sorted(pool, key=lambda n: float(np.abs(ring_key(self.descriptors[n]) - key).sum()))[: 2 * k]
        scored = [PlaceMatch(n, *descriptor_distance(desc, self.descriptors[n])) for n in near]
        return sorted(scored, key=lambda m: (m.distance, m.node))[:k]


@dataclass
class PlaceRecognizer:
    """The tour's place index, fed from the mapper's shared evidence (the same for every particle): node ``k``
    is indexed once node ``k + submap_nodes`` exists, its submap posed by the dead-reckoned node chain; each
    node's matches are looked up once, among the nodes at least ``min_separation`` older."""

    index: PlaceIndex
    max_distance: float
    min_separation: int
    candidates: int
    max_heading_gap_deg: float | None = None
    _poses: list[FloatArray] = field(default_factory=list)
    _matches: dict[int, list[PlaceMatch]] = field(default_factory=dict)

    def catch_up(self, relatives: list[FloatArray], scans: list[FloatArray]) -> None:
        """Extend the chain to every node (``relatives[k]``: node k in node k-1's frame) and index the final ones."""
        while len(self._poses) < len(relatives):
            k = len(self._poses)
            self._poses.append(np.zeros(3) if k == 0 else compose(self._poses[-1], relatives[k]))
        ready = len(self._poses) - self.index.submap_nodes
        est = np.array(self._poses)
        for k in range(len(self.index.descriptors), max(ready, 0)):
            self.index.add(k, self.index.describe(k, est, scans))

    @property
    def chain_length(self) -> int:
        """How many nodes :meth:`catch_up` has chained: a call with no more relatives than this does nothing."""
        return len(self._poses)

    def matches(self, node: int) -> list[PlaceMatch]:
        """Older nodes that look like ``node`` (descriptor distance at most ``max_distance``); empty until
        ``node`` is indexed."""
        found = self._matches.get(node)
        if found is None:
            if node not in self.index.descriptors:
                return []
            near = self.index.query(self.index.descriptors[node], k=self.candidates, before=node - self.min_separation)
            found = self._matches[node] = [
                m for m in near if m.distance <= self.max_distance and self.heading_gap_deg(node, m) <= self._gap_bound
            ]
        return found

    @property
    def _gap_bound(self) -> float:
        return math.inf if self.max_heading_gap_deg is None else self.max_heading_gap_deg

    def heading_gap_deg(self, node: int, match: PlaceMatch) -> float:
        """Degrees between the descriptor's heading of ``node`` in ``match.node``'s frame and the dead-reckoned
        chain's. The chain drifts in heading slowly (CSAIL: under 45° over 340 m of registered odometry) while a
        look-alike corridor or room turned by 90° matches at the turn, so a large gap marks a look-alike."""
        rel = between(self._poses[match.node], self._poses[node])[2]
        return angle_gap_deg(match.yaw, float(rel))
