"""Plan a guided tour: which rooms, in which order, and a smoothed collision-free path through them.

Shortest paths run on a coarse 8-connected grid of cells whose clearance is at least
``min_clearance`` (every fine pixel of the cell), with edge costs that grow as the clearance drops
below 1 m so the path keeps to the middle of corridors and doorways (scipy.sparse.csgraph.dijkstra).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage, sparse
from scipy.sparse import csgraph

from mapping.config import SimulationConfig
from mapping.simulation.floor_plan import FloorPlan

#: Clearance (m) below which edges cost more; a corridor centre is about this far from its walls.
_PREFERRED_CLEARANCE = 1.0
#: Weight of the clearance penalty: 2 means a step at zero clearance costs three times a free step.
_CLEARANCE_PENALTY = 2.0
#: Spacing (m) of the smoothed path samples, and the Gaussian smoothing scale (m).
PATH_STEP = 0.05
_SMOOTH_SIGMA = 0.4


@dataclass(frozen=True)
class TourPlan:
    """Rooms visited in order (``visits``, room indices; a room may repeat) and one path leg per visit.

    ``legs[k]`` runs from the previous stop (``start`` for k = 0) to the anchor of ``visits[k]``, as
    ``(M, 2)`` metres spaced about :data:`PATH_STEP` apart.
    """

    start_room: int
    start: tuple[float, float]
    visits: tuple[int, ...]
    legs: tuple[NDArray[np.float64], ...]

    @property
    def length(self) -> float:
        return float(sum(np.linalg.norm(np.diff(leg, axis=0), axis=1).sum() for leg in self.legs))


class _PlanGrid:
    """The coarse traversability grid and its weighted graph."""

    def __init__(self, floor: FloorPlan, *, cell: float, min_clearance: float) -> None:
        f = max(1, int(round(cell / floor.resolution)))
        h, w = floor.shape
        hc, wc = h // f, w // f
        clear = floor.clearance[: hc * f, : wc * f].reshape(hc, f, wc, f)
        self.f = f
        self.cell = f * floor.resolution
        self.clearance = clear.min(axis=(1, 3))
        self.ok = self.clearance >= min_clearance
        self.shape = (hc, wc)
        ids = np.full(self.ok.shape, -1, dtype=np.int64)
        ids[self.ok] = np.arange(int(self.ok.sum()))
        self.ids = ids
        self.rc = np.argwhere(self.ok)
        cost = 1.0 + _CLEARANCE_PENALTY * np.clip(1.0 - self.clearance / _PREFERRED_CLEARANCE, 0.0, 1.0)
        rows: list[NDArray[np.int64]] = []
        cols: list[NDArray[np.int64]] = []
        vals: list[NDArray[np.float64]] = []
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            a = self._shift(self.ok, 0, 0, dr, dc)
            b = self._shift(self.ok, dr, dc, dr, dc)
            m = a & b
            if dr and dc:
                # No corner cutting: both orthogonal neighbours must be free too.
                m &= self._shift(self.ok, dr, 0, dr, dc) & self._shift(self.ok, 0, dc, dr, dc)
            ia = self._shift(ids, 0, 0, dr, dc)[m]
            ib = self._shift(ids, dr, dc, dr, dc)[m]
            ca = self._shift(cost, 0, 0, dr, dc)[m]
            cb = self._shift(cost, dr, dc, dr, dc)[m]
            length = self.cell * (np.sqrt(2.0) if dr and dc else 1.0)
            rows += [ia, ib]
            cols += [ib, ia]
            v = 0.5 * (ca + cb) * length
            vals += [v, v]
        n = int(self.ok.sum())
        self.graph = sparse.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
        )

    @staticmethod
    def _shift(a: NDArray, dr: int, dc: int, sr: int, sc: int) -> NDArray:
        """View of ``a`` offset by ``(dr, dc)`` inside the window common to all offsets ``(sr, sc)``."""
        h, w = a.shape
        c0 = max(0, -sc)
        c1 = w - max(0, sc)
        return a[dr : h - sr + dr, c0 + dc : c1 + dc]

    def node_xy(self, floor: FloorPlan, nodes: NDArray[np.int64]) -> NDArray[np.float64]:
        rc = self.rc[nodes]
        centre = (rc + 0.5) * self.f - 0.5
        # Off the cell centre by unequal fractions of a pixel (inside the cell): a robot standing exactly on
        # a pixel corner with an axis-aligned heading would send its 45° beams exactly through pixel
        # corners, where the exact ray cast is ambiguous.
        return floor.pixel_to_world(centre[:, 0] - 0.31, centre[:, 1] + 0.17)


def _room_nodes(
    floor: FloorPlan, grid: _PlanGrid, component: NDArray[np.int64], start_comp: int | None
) -> dict[int, int]:
    """For each room, the reachable planning cell of largest clearance inside it (its visit point)."""
    rc = grid.rc
    fine_r = np.minimum(rc[:, 0] * grid.f + grid.f // 2, floor.shape[0] - 1)
    fine_c = np.minimum(rc[:, 1] * grid.f + grid.f // 2, floor.shape[1] - 1)
    room = floor.room_index[fine_r, fine_c]
    clear = grid.clearance[rc[:, 0], rc[:, 1]]
    reach = np.ones(component.shape, dtype=bool) if start_comp is None else component == start_comp
    out: dict[int, int] = {}
    for i in range(len(floor.rooms)):
        idx = np.flatnonzero(reach & (room == i))
        if idx.size:
            out[i] = int(idx[np.argmax(clear[idx])])
    return out


def _smooth(floor: FloorPlan, pts: NDArray[np.float64], min_clearance: float) -> NDArray[np.float64]:
    """Resample at :data:`PATH_STEP`, Gaussian-smooth, and keep raw points wherever smoothing would cut a corner."""
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] < 1e-9:
        return pts[:1].copy()
    n = max(2, int(np.ceil(s[-1] / PATH_STEP)) + 1)
    si = np.linspace(0.0, s[-1], n)
    raw = np.column_stack([np.interp(si, s, pts[:, 0]), np.interp(si, s, pts[:, 1])])
    sm = ndimage.gaussian_filter1d(raw, _SMOOTH_SIGMA / PATH_STEP, axis=0, mode="nearest")
    # Pin the ends (the start and the room's visit point) and blend in over one sigma.
    ramp = np.clip(np.minimum(si, si[-1] - si) / _SMOOTH_SIGMA, 0.0, 1.0)[:, None]
    sm = ramp * sm + (1.0 - ramp) * raw
    # Where smoothing would cut a corner, fall back to the raw path with a Gaussian blend around the spot
    # (a hard per-point fallback leaves kinks); widen the blend until every sample keeps its clearance.
    out = sm
    for width in (1.0, 2.0, 4.0):
        bad = floor.clearance_at(out) < min_clearance
        if not bad.any():
            return out
        gap = ndimage.distance_transform_edt(~bad) * PATH_STEP
        keep_raw = np.exp(-0.5 * (gap / (width * _SMOOTH_SIGMA)) ** 2)[:, None]
        out = keep_raw * raw + (1.0 - keep_raw) * sm
    bad = floor.clearance_at(out) < min_clearance
    out[bad] = raw[bad]
    return out


def plan_tour(floor: FloorPlan, *, config: SimulationConfig, rng: np.random.Generator) -> TourPlan:
    """Start at the elevator lobby (else the largest hallway), visit ``tour_rooms`` rooms, revisit some."""
    grid = _PlanGrid(floor, cell=config.plan_resolution, min_clearance=config.min_clearance)
    if grid.graph.shape[0] == 0:
        raise ValueError(f"{floor.name}: no free space with {config.min_clearance} m clearance")
    _, component = csgraph.connected_components(grid.graph, directed=False)
    # 1. Start: guided tours begin where visitors arrive.
    lobbies = [r for r in floor.rooms if r.category == "elevator_lobby"]
    halls = sorted((r for r in floor.rooms if r.category == "hallway"), key=lambda r: -r.area)
    sizes = np.bincount(component)
    cand = lobbies + halls + sorted(floor.rooms, key=lambda r: -r.area)
    anywhere = _room_nodes(floor, grid, component, None)
    big = [r.index for r in cand if r.index in anywhere and sizes[component[anywhere[r.index]]] >= 0.2 * sizes.max()]
    start_room = big[0]
    start_comp = int(component[anywhere[start_room]])
    nodes = _room_nodes(floor, grid, component, start_comp)
    start_node = nodes[start_room]
    # 2. Targets: one room of each non-hallway category first, then random rooms.
    pool = [i for i in nodes if i != start_room and floor.rooms[i].category != "hallway"]
    rng.shuffle(pool)
    first: list[int] = []
    for cat in sorted({floor.rooms[i].category for i in pool}):
        first.append(next(i for i in pool if floor.rooms[i].category == cat))
    rest = [i for i in pool if i not in first]
    targets = (first + rest)[: config.tour_rooms]
    if not targets:
        raise ValueError(f"{floor.name}: no room reachable from the start with {config.min_clearance} m clearance")
    # 3. Order: greedy nearest neighbour on path cost from the start.
    sources = [start_node] + [nodes[i] for i in targets]
    dist, pred = csgraph.dijkstra(grid.graph, directed=False, indices=sources, return_predecessors=True)
    order: list[int] = []
    cur = 0
    left = list(range(1, len(sources)))
    while left:
        nxt = min(left, key=lambda k: dist[cur, sources[k]])
        order.append(nxt)
        left.remove(nxt)
        cur = nxt
    # 4. Revisits: a share of the rooms again, each later than its first visit.
    n_re = int(round(config.revisit_fraction * len(order)))
    seq = list(order)
    for k in rng.permutation(len(order))[:n_re]:
        room_k = order[int(k)]
        pos = seq.index(room_k)
        allowed = [p for p in range(pos + 2, len(seq) + 1) if seq[p - 1] != room_k and (p == len(seq) or seq[p] != room_k)]
        if allowed:
            seq.insert(int(rng.choice(allowed)), room_k)
    # 5. Legs, capped at max_tour_length.
    legs: list[NDArray[np.float64]] = []
    visits: list[int] = []
    total = 0.0
    prev = 0
    for k in seq:
        path = [sources[k]]
        while path[-1] != sources[prev]:
            path.append(int(pred[prev, path[-1]]))
        pts = grid.node_xy(floor, np.array(path[::-1]))
        leg = _smooth(floor, pts, config.min_clearance)
        length = float(np.linalg.norm(np.diff(leg, axis=0), axis=1).sum())
        if visits and total + length > config.max_tour_length:
            break
        legs.append(leg)
        visits.append(targets[k - 1])
        total += length
        prev = k
    start_xy = tuple(float(v) for v in grid.node_xy(floor, np.array([start_node]))[0])
    return TourPlan(start_room, start_xy, tuple(visits), tuple(legs))  # type: ignore[arg-type]
