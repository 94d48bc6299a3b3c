"""Node similarity and the bisections of node sets, shared by all particles (part of
:mod:`mapping.filter.shared_evidence`): what step 1a (:mod:`mapping.filter.regions`) and the merge gate
(:mod:`mapping.filter.merge`) read.

The similarity of two nodes is ``regions.similarity``'s: co-visibility (:mod:`mapping.filter.covisibility`,
default), the paper's laser-point overlap (:mod:`mapping.filter.laser_overlap`), their mix, or the overlap of
the free space the nodes' scans sensed (:mod:`mapping.sensed_area`).

Approximation (documented in docs/semantic-graph.md): a similarity value between two nodes is computed once,
with the poses of the first particle that asks, and reused by all. It only depends on the two nodes' relative
pose, which particles agree on for nodes of one region.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from mapping.config import SemmapConfig
from mapping.filter.covisibility import NodeView, covisibility
from mapping.filter.doorways import Passages
from mapping.filter.laser_overlap import directed_overlap
from mapping.filter.lru import Lru
from mapping.filter.node_store import NodeStore
from mapping.filter.nodes import PosedScan
from mapping.filter.regions import Bisection, bisect
from mapping.geometry import between
from mapping.sensed_area import SensedArea, area_overlap, build_sensed_area

FloatArray = NDArray[np.float64]


class Similarity:
    """Cached node similarities, node views and sensed areas, and the bisection of each node set asked for."""

    def __init__(self, config: SemmapConfig, store: NodeStore) -> None:
        self.config = config
        self.store = store
        self._overlap: dict[tuple[int, int], float] = {}
        self._views: dict[int, list[tuple[FloatArray, FloatArray, FloatArray]]] = {}
        self._areas: dict[int, SensedArea] = {}
        self._node_views: dict[int, NodeView] = {}
        self._bisections = Lru(512)
        self.passages = Passages(slab=config.doorways.slab)

    def add_posed_scan(self, posed: PosedScan) -> None:
        """Record the scan's lateral clearance (doorway evidence, :mod:`mapping.filter.doorways`); with
        ``similarity = "area"`` also keep the scan for its node's sensed area (built once the node is final)."""
        self.passages.add_scan(posed.node, posed.points, float(posed.laser_origin[0]))
        if self.config.regions.similarity == "area":
            node = self.store.nodes[posed.node]
            view = (between(node.odom, posed.odom), posed.laser_origin, posed.points)
            self._views.setdefault(posed.node, []).append(view)

    def cached(self, i: int, j: int) -> bool:
        """Whether the similarity of nodes ``i`` and ``j`` was computed already (and is read from the cache)."""
        return ((i, j) if i < j else (j, i)) in self._overlap

    def overlap(self, i: int, j: int, est: FloatArray) -> float:
        """The similarity of nodes ``i`` and ``j``: the cached value, else computed at ``est`` and cached."""
        key = (i, j) if i < j else (j, i)
        v = self._overlap.get(key)
        if v is None:
            v, final = self._compute(i, j, est)
            if final:
                self._overlap[key] = v
        return v

    def peek(self, i: int, j: int, est: FloatArray) -> float:
        """:meth:`overlap` for diagnostics: the cached value, else computed at ``est`` and *not* cached, so an
        observer reading similarities never decides the value the mapper later reads (the cache keeps the first
        asker's poses)."""
        v = self._overlap.get((i, j) if i < j else (j, i))
        return self._compute(i, j, est)[0] if v is None else v

    def _compute(self, i: int, j: int, est: FloatArray) -> tuple[float, bool]:
        """The similarity at ``est`` and whether it is final (the newest node's sensed area still grows)."""
        r = self.config.regions.overlap_radius
        a, b = self.store.scans[i], self.store.scans[j]
        kind = self.config.regions.similarity
        if kind in ("visibility", "mixed"):
            cfg = self.config.regions
            narrow = {} if cfg.visibility_narrowing is None else {
                "narrow_aperture": cfg.visibility_narrowing_aperture, "narrowing": cfg.visibility_narrowing,
                "clearance_a": self.passages.own[i], "clearance_b": self.passages.own[j],
                "narrow_returns": cfg.visibility_narrowing_returns,
            }  # fmt: skip
            # regions.visibility_corridor (beyond the paper; docs/semantic-graph.md "Corridors narrower than
            # a door"): an opening as wide as the space both nodes stand in is no doorway between them.
            corridor = math.inf if cfg.visibility_corridor is None else cfg.visibility_corridor * max(
                self.passages.own[i], self.passages.own[j])
            v = covisibility(
                self.view(i), est[i], self.view(j), est[j], margin=cfg.visibility_margin,
                min_aperture=cfg.visibility_aperture, corridor=corridor, **narrow,
            )
            if kind == "mixed":
                v = 0.5 * v + 0.25 * (
                    directed_overlap(a, est[i], b, est[j], radius=r) + directed_overlap(b, est[j], a, est[i], radius=r)
                )
        elif kind == "area":
            v = area_overlap(self.sensed_area(i), est[i], self.sensed_area(j), est[j])
            if max(i, j) == len(self.store.nodes) - 1:
                return v, False  # the newest node's area still grows with its next scans: not cached
        else:
            v = 0.5 * (
                directed_overlap(a, est[i], b, est[j], radius=r) + directed_overlap(b, est[j], a, est[i], radius=r)
            )
        return v, True

    def view(self, node: int) -> NodeView:
        """The node's beams for the co-visibility test (built once)."""
        v = self._node_views.get(node)
        if v is None:
            v = NodeView(self.store.nodes[node].scan, open_range=self.config.regions.visibility_open_range)
            self._node_views[node] = v
        return v

    def sensed_area(self, node: int) -> SensedArea:
        """Free space sensed by the node's scans (final once the next node exists)."""
        area = self._areas.get(node)
        if area is None:
            cfg = self.config.regions
            area = build_sensed_area(self._views[node], resolution=cfg.area_resolution, max_range=cfg.area_max_range)
            if node < len(self.store.nodes) - 1:
                self._areas[node] = area
                del self._views[node]
        return area

    def bisection(self, members: tuple[int, ...], est: FloatArray) -> Bisection:
        """The normalised-cut bisection of ``members`` by their similarity matrix (cached per node set)."""
        cut = self._bisections.get(members)
        if cut is None:
            k = len(members)
            w = np.eye(k)
            for a in range(k):
                for b in range(a + 1, k):
                    w[a, b] = w[b, a] = self.overlap(members[a], members[b], est)
            cut = bisect(w)
            self._bisections.put(members, cut)
        return cut
