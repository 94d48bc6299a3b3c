"""What the viewer draws, extracted from the mapper's snapshot as plain arrays (runs in the mapper's host process)."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from mapping.geometry import transform_points
from mapping.map_export import occupancy_grid
from mapping.snapshot import MapSnapshot, ParticleSnapshot

Z_NODES, Z_GRID, Z_PIES = 0.05, -0.01, 0.02
PIE_RADIUS = 0.6  # metres: a region's pie on the ground at its nodes' centroid
PIE_STEPS = 64  # fan triangles of a full disc (a wedge gets its share, at least one)
SCALE_BAR = 5  # metres of the ground scale bar, ticked every metre
ARC_STEPS = 8  # segments of a region edge's arc
ALL_SCANS_MAX_POINTS = 40_000  # the "all scans" layer keeps every k-th point beyond this (k the smallest that fits)
# The categories' colours, by index in the particle's ``categories`` (fixed, so a colour means the same category
# in every session and view; 12 well-separated hues, cycled beyond).
PALETTE: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
    (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207), (255, 215, 0), (0, 0, 128),
)  # fmt: skip


def category_colour(index: int) -> tuple[int, int, int]:
    """The fixed colour of the category at ``index`` of a particle's ``categories``."""
    return PALETTE[index % len(PALETTE)]


def readable(name: str) -> str:
    """A vocabulary name as words: ``conference_room`` -> ``conference room``."""
    return " ".join(name.replace("_", " ").split())


class Pie(NamedTuple):
    """One region's category pie: wedges ``(category index, start, end)`` in radians, counter-clockwise from +x;
    each wedge spans ``2 pi P(C_r = c)`` (the distribution renormalised to sum to one)."""

    region: int
    centre: np.ndarray  # (2,) world x, y
    wedges: tuple[tuple[int, float, float], ...]


def pie_of(region: int, centre: np.ndarray, category: np.ndarray) -> Pie:
    """The pie of a region's category marginal (zero-probability categories get no wedge)."""
    cat = np.clip(np.asarray(category, dtype=np.float64), 0.0, None)
    total = float(cat.sum())
    frac = cat / total if total > 0 else np.full(len(cat), 1.0 / max(1, len(cat)))
    ends = 2 * np.pi * np.cumsum(frac)
    starts = ends - 2 * np.pi * frac
    wedges = tuple((j, float(starts[j]), float(ends[j])) for j in range(len(cat)) if frac[j] > 0)
    return Pie(region, np.asarray(centre, dtype=np.float64).copy(), wedges)


def wedge_mesh(centre: np.ndarray, start: float, end: float, radius: float = PIE_RADIUS,
               z: float = Z_PIES) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(vertices (V, 3), faces (F, 3)) of a flat wedge on the plane ``z``: a fan about the centre."""
    steps = max(1, int(np.ceil(PIE_STEPS * (end - start) / (2 * np.pi))))
    a = np.linspace(start, end, steps + 1)
    rim = np.column_stack([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a), np.full(steps + 1, z)])
    verts = np.vstack([[centre[0], centre[1], z], rim])
    k = np.arange(1, steps + 1)
    faces = np.column_stack([np.zeros(steps, int), k, k + 1])
    return verts, faces


def category_meshes(pies: list[Pie], n_categories: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per category index, one mesh of its wedges in every pie (empty arrays when it has none)."""
    parts: list[list[tuple[np.ndarray, np.ndarray]]] = [[] for _ in range(n_categories)]
    for pie in pies:
        for j, a0, a1 in pie.wedges:
            parts[j].append(wedge_mesh(pie.centre, a0, a1))
    out = []
    for meshes in parts:
        verts, faces, base = [], [], 0
        for v, f in meshes:
            verts.append(v)
            faces.append(f + base)
            base += len(v)
        out.append((np.vstack(verts) if verts else np.zeros((0, 3)), np.vstack(faces) if faces else np.zeros((0, 3), int)))
    return out


def scale_bar(corner: np.ndarray, length: int = SCALE_BAR) -> np.ndarray:
    """Segments (k, 2, 3) of a ``length`` m bar along +x from ``corner`` on the ground, a tick every metre
    (the end ticks twice as tall)."""
    x0, y0, z = float(corner[0]), float(corner[1]), 0.0
    segs = [[[x0, y0, z], [x0 + length, y0, z]]]
    for m in range(length + 1):
        h = 0.3 if m in (0, length) else 0.15
        segs.append([[x0 + m, y0, z], [x0 + m, y0 + h, z]])
    return np.array(segs, dtype=np.float64)


def edge_arc(a: np.ndarray, b: np.ndarray, z: float = Z_NODES, steps: int = ARC_STEPS) -> np.ndarray:
    """Segments (steps, 2, 3) of a thin arc from ``a`` to ``b`` (world x, y), rising above the ground in between
    (a parabola, height 0.1 m + 10 % of the span) so that it reads as a link, not as a wall."""
    t = np.linspace(0.0, 1.0, steps + 1)
    xy = (1 - t)[:, None] * a[None, :2] + t[:, None] * b[None, :2]
    height = 0.1 + 0.1 * float(np.hypot(*(b[:2] - a[:2])))
    pts = np.column_stack([xy, z + 4 * height * t * (1 - t)])
    return np.stack([pts[:-1], pts[1:]], axis=1)


def boundary_pair(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The closest pair of points (one of ``a`` (m, 2), one of ``b`` (k, 2)): where two regions' nodes meet."""
    d = ((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2)
    i, j = np.unravel_index(int(np.argmin(d)), d.shape)
    return a[i], b[j]


def all_scan_points(snap: MapSnapshot, poses: np.ndarray, n: int, cap: int = ALL_SCANS_MAX_POINTS) -> np.ndarray:
    """The returned points (k, 3) of the first ``n`` node scans at ``poses``, every ``stride``-th kept so at most
    ``cap`` remain."""
    parts = [transform_points(poses[i], snap.nodes[i].points) for i in range(n) if len(snap.nodes[i].points)]
    if not parts:
        return np.zeros((0, 3))
    pts = np.vstack(parts)
    pts = pts[:: int(np.ceil(len(pts) / cap))]
    return np.column_stack([pts, np.full(len(pts), Z_NODES)])


def drawn_particle(snap: MapSnapshot, particle: int | None, upto: int | None) -> tuple[ParticleSnapshot | None, int, bool]:
    """(the particle drawn, the nodes drawn, whether it is the filter's past belief): the ML particle at a past node
    is the one the filter held then (the snapshot's history); any other is today's, cut at ``upto``."""
    ml = snap.ml if snap.nodes else None
    p = ml if particle is None or particle >= len(snap.particles) else snap.particles[particle]
    n = len(snap.nodes) if upto is None else min(upto, len(snap.nodes))
    if p is not None and p is ml and n < len(snap.nodes) and snap.history is not None and 1 <= n <= snap.history.count:
        return snap.history.at(n), n, True
    return p, n, False


class SceneState:
    """Arrays drawn for one particle (an index, None = ML) up to node ``upto``, from a :class:`MapSnapshot`.

    The ML particle at a past node (``upto`` below the node count) is the one the filter held then, from the
    snapshot's history (:class:`mapping.snapshot.MapHistory`): its regions, labels, pies, edges and poses of that
    time (``past`` is True). Another particle at a past node is today's estimate of it, cut at ``upto``.
    """

    def __init__(self, snap: MapSnapshot, particle: int | None, upto: int | None, all_scans: bool = False) -> None:
        ml = snap.ml if snap.nodes else None
        p, n, self.past = drawn_particle(snap, particle, upto)
        self.n_particles = len(snap.particles)
        self.ml_id = ml.id if ml is not None else 0
        self.n_total = len(snap.nodes)
        self.n_shown = n
        self.particle_id = p.id if p is not None else -1  # the drawn particle's id and weight (then, when past)
        self.weight = p.weight if p is not None else 0.0
        self.categories: tuple[str, ...] = p.categories if p is not None else ()
        self.pies: list[Pie] = []
        self.legend: list[tuple[str, tuple[int, int, int]]] = []  # (category, colour) of every wedge drawn
        self.scale_bar = np.zeros((0, 2, 3))
        self.scale_at = np.zeros(3)  # where the bar's "5 m" label goes
        self.all_scans = np.zeros((0, 3))
        self.ghosts: list[np.ndarray] = []
        self.ghost_weights: list[tuple[int, float]] = []  # (particle index, normalised weight) of each ghost
        if p is None or n == 0:
            self.nodes = np.zeros((0, 3))
            self.regions = np.zeros(0, int)
            self.labels: list[tuple[int, np.ndarray, str]] = []
            self.edges = np.zeros((0, 2, 3))
            self.scan = np.zeros((0, 3))
            self.pose = np.zeros(3)
            return
        est = p.poses[:n]
        self.pose = est[-1].copy()
        self.nodes = np.column_stack([est[:, 0], est[:, 1], np.full(n, Z_NODES)])
        self.regions = np.array(p.region_of[:n])
        self.labels = []
        members_xy: dict[int, np.ndarray] = {}
        for r in sorted(set(self.regions.tolist())):
            region = p.region(r)
            members = [i for i in region.nodes if i < n]
            if not members:
                continue
            members_xy[r] = est[members, :2]
            c = members_xy[r].mean(axis=0)
            pie = pie_of(r, c, region.category)
            self.pies.append(pie)
            top = max(pie.wedges, key=lambda w: w[2] - w[1]) if pie.wedges else None
            text = f"R{r} {readable(p.labels[int(np.argmax(region.labels))])}"
            if top is not None:
                text += f" · {readable(p.categories[top[0]])} {(top[2] - top[1]) / (2 * np.pi):.0%}"
            self.labels.append((r, c, text))
        used = sorted({j for pie in self.pies for j, _, _ in pie.wedges})
        self.legend = [(p.categories[j], category_colour(j)) for j in used]
        corner = est[:, :2].min(axis=0) - 1.0
        self.scale_bar = scale_bar(corner)
        self.scale_at = np.array([corner[0] + SCALE_BAR / 2, corner[1] - 0.2, 0.0])
        # A region edge joins the two regions where their nodes are closest (their shared boundary), as a thin arc.
        arcs = [edge_arc(*boundary_pair(members_xy[a], members_xy[b]))
                for a, b in p.region_edges if a in members_xy and b in members_xy]  # fmt: skip
        self.edges = np.concatenate(arcs) if arcs else np.zeros((0, 2, 3))
        last = snap.nodes[n - 1].points
        pts = transform_points(est[-1], last) if len(last) else np.zeros((0, 2))
        self.scan = np.column_stack([pts, np.full(len(pts), 0.1)]) if len(pts) else np.zeros((0, 3))
        if all_scans:
            self.all_scans = all_scan_points(snap, est, n)
        for i, q in enumerate(snap.particles):  # every particle but the one drawn (at a past node: all of today's)
            if (q is p) or len(q.poses) < n:
                continue
            self.ghosts.append(q.poses[:n, :2].copy())
            self.ghost_weights.append((i, float(q.weight)))


def scene_state(snap: MapSnapshot, particle: int | None, upto: int | None, grid_resolution: float | None,  # type: ignore[no-untyped-def]
                all_scans: bool = False):
    """The scene of ``particle`` (None = ML) up to node ``upto`` (None = all), and the occupancy grid when asked
    (``grid_resolution``: of the nodes and poses drawn, so at a past node the grid the filter had then)."""
    state = SceneState(snap, particle, upto, all_scans)
    grid = None
    p, n, _ = drawn_particle(snap, particle, upto)
    if grid_resolution and snap.nodes and p is not None:
        drawn = dataclasses.replace(snap, nodes=snap.nodes[:n], particles=(p,), ml_index=0)
        grid = occupancy_grid(drawn, resolution=grid_resolution)
    return state, grid
