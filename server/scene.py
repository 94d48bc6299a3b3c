"""What the viewer draws, extracted from the mapper's snapshot as plain arrays (runs in the mapper's host process)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from mapping.geometry import transform_points
from mapping.map_export import occupancy_grid
from mapping.snapshot import MapSnapshot

Z_NODES, Z_GRID, Z_PIES = 0.05, -0.01, 0.02
PIE_RADIUS = 0.6  # metres: a region's pie on the ground at its nodes' centroid
PIE_STEPS = 64  # fan triangles of a full disc (a wedge gets its share, at least one)
SCALE_BAR = 5  # metres of the ground scale bar, ticked every metre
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


class SceneState:
    """Arrays drawn for one particle (an index, None = ML) up to node ``upto``, from a :class:`MapSnapshot`."""

    def __init__(self, snap: MapSnapshot, particle: int | None, upto: int | None) -> None:
        ml = snap.ml if snap.nodes else None
        p = ml if particle is None or particle >= len(snap.particles) else snap.particles[particle]
        self.n_particles = len(snap.particles)
        self.ml_id = ml.id if ml is not None else 0
        n = len(snap.nodes) if upto is None else min(upto, len(snap.nodes))
        self.n_total = len(snap.nodes)
        self.categories: tuple[str, ...] = p.categories if p is not None else ()
        self.pies: list[Pie] = []
        self.legend: list[tuple[str, tuple[int, int, int]]] = []  # (category, colour) of every wedge drawn
        self.scale_bar = np.zeros((0, 2, 3))
        self.scale_at = np.zeros(3)  # where the bar's "5 m" label goes
        if p is None or n == 0:
            self.nodes = np.zeros((0, 3))
            self.regions = np.zeros(0, int)
            self.labels: list[tuple[int, np.ndarray, str]] = []
            self.edges = np.zeros((0, 2, 3))
            self.scan = np.zeros((0, 3))
            self.pose = np.zeros(3)
            self.ghosts: list[np.ndarray] = []
            return
        est = p.poses[:n]
        self.pose = est[-1].copy()
        self.nodes = np.column_stack([est[:, 0], est[:, 1], np.full(n, Z_NODES)])
        self.regions = np.array(p.region_of[:n])
        self.labels = []
        centres: dict[int, np.ndarray] = {}
        for r in sorted(set(self.regions.tolist())):
            region = p.region(r)
            members = [i for i in region.nodes if i < n]
            if not members:
                continue
            c = est[members, :2].mean(axis=0)
            centres[r] = c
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
        segs = [
            [[*centres[a], 0.3], [*centres[b], 0.3]]
            for a, b in p.region_edges if a in centres and b in centres
        ]  # fmt: skip
        self.edges = np.array(segs, dtype=np.float64).reshape(-1, 2, 3)
        last = snap.nodes[n - 1].points
        pts = transform_points(est[-1], last) if len(last) else np.zeros((0, 2))
        self.scan = np.column_stack([pts, np.full(len(pts), 0.1)]) if len(pts) else np.zeros((0, 3))
        self.ghosts = [q.poses[:n, :2].copy() for q in snap.particles if q is not p and len(q.poses) >= n]


def scene_state(snap: MapSnapshot, particle: int | None, upto: int | None, grid_resolution: float | None):  # type: ignore[no-untyped-def]
    """The scene of ``particle`` (None = ML) up to node ``upto`` (None = all), and the occupancy grid when asked."""
    grid = occupancy_grid(snap, resolution=grid_resolution) if grid_resolution and snap.nodes else None
    return SceneState(snap, particle, upto), grid
