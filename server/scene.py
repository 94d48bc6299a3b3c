"""What the viewer draws, extracted from a mapper as plain arrays (runs in the mapper's host process)."""

from __future__ import annotations

import numpy as np

from mapping.geometry import transform_points
from mapping.map_export import occupancy_grid
from mapping.semantic_graph import SemanticGraphMapper

Z_NODES, Z_GRID = 0.05, -0.01


class SceneState:
    """Arrays drawn for one particle, extracted from the mapper under its lock (cheap, pure numpy)."""

    def __init__(self, m: SemanticGraphMapper, particle: int | None, upto: int | None) -> None:
        ml = m.ml_particle() if m.nodes else None
        p = ml if particle is None or particle >= len(m.particles) else m.particles[particle]
        self.n_particles = len(m.particles)
        self.ml_id = ml.id if ml is not None else 0
        n = len(m.nodes) if upto is None else min(upto, len(m.nodes))
        self.n_total = len(m.nodes)
        if p is None or n == 0:
            self.nodes = np.zeros((0, 3))
            self.regions = np.zeros(0, int)
            self.labels: list[tuple[int, np.ndarray, str]] = []
            self.edges = np.zeros((0, 2, 3))
            self.scan = np.zeros((0, 3))
            self.pose = np.zeros(3)
            self.ghosts: list[np.ndarray] = []
            return
        est = p.est[:n]
        self.pose = est[-1].copy()
        self.nodes = np.column_stack([est[:, 0], est[:, 1], np.full(n, Z_NODES)])
        self.regions = np.array([p.topology.region_of[i] for i in range(n)])
        sem = p.semantics
        self.labels = []
        centres: dict[int, np.ndarray] = {}
        for r in sorted(set(self.regions.tolist())):
            members = [i for i in p.topology.members.get(r, []) if i < n]
            if not members:
                continue
            c = est[members, :2].mean(axis=0)
            centres[r] = c
            cat = sem.category_distribution(r)
            lab = sem.label_distribution(r)
            top_c = np.argsort(cat)[::-1][:3]
            bars = "  ".join(f"{sem.categories[j]} {'█' * max(1, round(8 * cat[j]))}" for j in top_c)
            text = f"R{r}: {sem.labels[int(np.argmax(lab))]}\n{bars}"
            self.labels.append((r, c, text))
        segs = [
            [[*centres[a], 0.3], [*centres[b], 0.3]]
            for a, b in sorted(p.topology.adjacency()) if a in centres and b in centres
        ]  # fmt: skip
        self.edges = np.array(segs, dtype=np.float64).reshape(-1, 2, 3)
        pts = transform_points(est[-1], m.nodes[n - 1].points) if len(m.nodes[n - 1].points) else np.zeros((0, 2))
        self.scan = np.column_stack([pts, np.full(len(pts), 0.1)]) if len(pts) else np.zeros((0, 3))
        self.ghosts = [q.est[:n, :2].copy() for q in m.particles if q is not p and len(q.est) >= n]



def scene_state(mapper: SemanticGraphMapper, particle: int | None, upto: int | None, grid_resolution: float | None):  # type: ignore[no-untyped-def]
    """The scene of ``particle`` (None = ML) up to node ``upto`` (None = all), and the occupancy grid when asked."""
    grid = occupancy_grid(mapper, resolution=grid_resolution) if grid_resolution and mapper.nodes else None
    return SceneState(mapper, particle, upto), grid
