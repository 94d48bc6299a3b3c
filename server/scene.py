"""What the viewer draws, extracted from the mapper's snapshot as plain arrays (runs in the mapper's host process)."""

from __future__ import annotations

import numpy as np

from mapping.geometry import transform_points
from mapping.map_export import occupancy_grid
from mapping.snapshot import MapSnapshot

Z_NODES, Z_GRID = 0.05, -0.01


class SceneState:
    """Arrays drawn for one particle (an index, None = ML) up to node ``upto``, from a :class:`MapSnapshot`."""

    def __init__(self, snap: MapSnapshot, particle: int | None, upto: int | None) -> None:
        ml = snap.ml if snap.nodes else None
        p = ml if particle is None or particle >= len(snap.particles) else snap.particles[particle]
        self.n_particles = len(snap.particles)
        self.ml_id = ml.id if ml is not None else 0
        n = len(snap.nodes) if upto is None else min(upto, len(snap.nodes))
        self.n_total = len(snap.nodes)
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
            cat, lab = region.category, region.labels
            top_c = np.argsort(cat)[::-1][:3]
            bars = "  ".join(f"{p.categories[j]} {'█' * max(1, round(8 * cat[j]))}" for j in top_c)
            text = f"R{r}: {p.labels[int(np.argmax(lab))]}\n{bars}"
            self.labels.append((r, c, text))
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
