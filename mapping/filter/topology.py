"""The topology G of one particle: node→region assignment and region edges (ICRA 2014 §III, eq. 4).

Regions are sets of nodes; region ids are never reused within a particle, so an id in the
exported map names one region for the whole run. Region adjacency is the union of

* the edges implied by consecutive nodes that lie in different regions, and
* the accepted (scan-matched) region edges of §IV-A.2,

which is exactly what the semantic-map contract exports as ``region_edges``.
"""

from __future__ import annotations

from collections import deque

import numpy as np


class Topology:
    """Node→region assignment plus accepted region edges; cheap to copy (plain Python containers)."""

    __slots__ = ("region_of", "members", "accepted", "_next_id")

    def __init__(self) -> None:
        self.region_of: list[int] = []  # node id → region id (node ids are 0..n-1)
        self.members: dict[int, list[int]] = {}  # region id → node ids, ascending
        self.accepted: set[tuple[int, int]] = set()  # scan-matched region edges, (min, max)
        self._next_id = 0

    # -- queries ---------------------------------------------------------------------------
    @property
    def n_nodes(self) -> int:
        return len(self.region_of)

    @property
    def current_region(self) -> int:
        """The region of the newest node (R_c of §IV-A)."""
        return self.region_of[-1]

    def regions(self) -> list[int]:
        return sorted(self.members)

    def adjacency(self, *, walked_only: bool = False) -> set[tuple[int, int]]:
        """Region edges: consecutive nodes in different regions ∪ accepted edges (without them when
        ``walked_only``), as ``(min, max)`` pairs."""
        edges = set() if walked_only else set(self.accepted)
        r = self.region_of
        for a, b in zip(r, r[1:]):
            if a != b:
                edges.add((min(a, b), max(a, b)))
        return edges

    def neighbours(self, region: int) -> set[int]:
        out: set[int] = set()
        for a, b in self.adjacency():
            if a == region:
                out.add(b)
            elif b == region:
                out.add(a)
        return out

    def hop_distances(self, source: int) -> dict[int, int]:
        """Breadth-first region hops from ``source`` over :meth:`adjacency`."""
        adj: dict[int, list[int]] = {r: [] for r in self.members}
        for a, b in self.adjacency():
            adj[a].append(b)
            adj[b].append(a)
        dist = {source: 0}
        queue = deque([source])
        while queue:
            u = queue.popleft()
            for v in adj[u]:
                if v not in dist:
                    dist[v] = dist[u] + 1
                    queue.append(v)
        return dist

    # -- updates (Algorithm 1 step 1) ------------------------------------------------------
    def new_region(self) -> int:
        rid = self._next_id
        self._next_id += 1
        self.members[rid] = []
        return rid

    def add_node(self, node: int, region: int | None = None) -> int:
        """Append node ``node`` (must be the next id) to ``region`` (default: the current region, or a new one)."""
        if node != len(self.region_of):
            raise ValueError(f"nodes must be added in order: expected {len(self.region_of)}, got {node}")
        if region is None:
            region = self.region_of[-1] if self.region_of else self.new_region()
        self.region_of.append(region)
        self.members[region].append(node)
        return region

    def split(self, region: int, moved: list[int]) -> int:
        """Move ``moved`` nodes of ``region`` into a new region R_i; returns its id (§IV-A.1)."""
        moved_set = set(moved)
        keep = [n for n in self.members[region] if n not in moved_set]
        if not keep or len(keep) == len(self.members[region]):
            raise ValueError("a split must leave nodes on both sides")
        new = self.new_region()
        self.members[region] = keep
        self.members[new] = sorted(moved_set)
        for n in moved_set:
            self.region_of[n] = new
        return new

    def merge(self, keep: int, absorb: int) -> None:
        """Merge region ``absorb`` into ``keep`` (§IV-A.3); accepted edges follow their nodes."""
        if keep == absorb:
            return
        for n in self.members[absorb]:
            self.region_of[n] = keep
        self.members[keep] = sorted(self.members[keep] + self.members.pop(absorb))
        remapped: set[tuple[int, int]] = set()
        for a, b in self.accepted:
            a = keep if a == absorb else a
            b = keep if b == absorb else b
            if a != b:
                remapped.add((min(a, b), max(a, b)))
        self.accepted = remapped

    def accept_edge(self, a: int, b: int) -> None:
        if a != b:
            self.accepted.add((min(a, b), max(a, b)))

    def copy(self) -> Topology:
        t = Topology()
        t.region_of = list(self.region_of)
        t.members = {k: list(v) for k, v in self.members.items()}
        t.accepted = set(self.accepted)
        t._next_id = self._next_id
        return t

    def mean_node(self, region: int, poses: np.ndarray) -> int:
        """The node whose pose is closest to the region's average position (§IV-A.2)."""
        nodes = self.members[region]
        xy = poses[nodes, :2]
        centre = xy.mean(axis=0)
        return nodes[int(np.argmin(((xy - centre) ** 2).sum(axis=1)))]
