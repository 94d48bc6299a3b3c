"""Candidate regions: rooms the laser saw through a doorway but the robot never entered (issue 19 item 3).

Regions are sets of trajectory nodes (ICRA 2014 §III-A), so a room seen from the corridor through its door has no
region, and an allocentric description of it ("the lab is through the door on the left", "the kitchen is down the
hall") could only land on a wrong mapped region or on "not mapped" (``LanguageConfig.unmapped_mass``). Here the
node scans, at one particle's pose estimates, are rasterised into a free-space grid (free along each returned beam
from the laser, occupied at its end: the rule of :func:`mapping.map_export.occupancy_grid`, at a coarser cell).
The *core* of the free space is the cells farther than half a door width (``bisection.door_width``, the doorway
threshold of :mod:`mapping.filter.doorways`) from anything not free: a doorway, a passage narrower than a door,
has no core, so the core falls apart into one piece per room, the corridor and each room the laser looked into
being separate. A core piece within half a door width of a node is mapped space (the robot stood there: some
region covers it); every other piece, grown back over the free cells within half a door width of it, is a
candidate region when its area reaches ``candidate_min_area``. It is described to the relation models by its
free cells pooled on a 1 m lattice (``candidate_lattice``), points standing in for the nodes a visit would have
left, so the centroid, extent and door of the seen part of the room are what the relations measure.

Deviation from the paper (docs/language.md, "Candidate regions"): the paper grounds allocentric language to
regions only (landmarks marginalised), and names unexplored space as future work. Candidates are no regions of
the semantic graph: they have no nodes, no label variable and no appearance, so a clause's mass on a candidate
is recorded in its grounding (``ClauseGrounding.candidates``), competing with the mapped regions and with "not
mapped" for the clause's one referent, and it reaches the map only once the robot enters the room: that room then
holds nodes, the candidate is gone and re-grounding (``Narration.hear``'s window, ``finish()``) gives the room's
new region the label.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from mapping.config import SemmapConfig
from mapping.filter.nodes import Node

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.language.grounding import Narration

FloatArray = NDArray[np.float64]
#: Pose estimates of this many particle states are kept (a mapper's particles, plus re-grounding in between).
_CACHE = 32


@dataclass(frozen=True)
class CandidateRegion:
    """Free space seen beyond a doorway that no node's region covers, in the map frame of one particle."""

    centroid: tuple[float, float]
    area: float  # m² of free cells
    extent: tuple[float, float, float, float]  # x_min, y_min, x_max, y_max of its free cells
    points: FloatArray  # (k, 2) its free cells pooled on the lattice: what the relation models measure

    def contains(self, xy: FloatArray, *, margin: float = 0.0) -> bool:
        """Whether point ``xy`` lies inside the extent (grown by ``margin`` metres)."""
        x0, y0, x1, y1 = self.extent
        return bool(x0 - margin <= xy[0] <= x1 + margin and y0 - margin <= xy[1] <= y1 + margin)


class FreeSpace:
    """The candidate regions of any particle's pose estimates, from the tour's node scans (shared by every particle
    of one mapper; ``nodes`` is read as it grows). Each node's free and occupied samples are computed once, in the
    node frame; the grid is made per distinct pose estimate and kept for the latest few."""

    def __init__(self, nodes: Sequence[Node], *, door_width: float, resolution: float, min_area: float,
                 max_range: float, lattice: float) -> None:
        self.nodes = nodes
        self.door_width = door_width
        self.resolution = resolution
        self.min_area = min_area
        self.max_range = max_range
        self.lattice = lattice
        self._samples: list[tuple[NDArray[np.float32], NDArray[np.float32]]] = []
        self._cache: OrderedDict[bytes, list[CandidateRegion]] = OrderedDict()

    def _node_samples(self, k: int) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Free samples (every ``resolution`` along each returned beam, short of its end) and the returned beams'
        ends of node ``k``'s scan, base frame; beams longer than ``max_range`` are free up to it and mark nothing."""
        while len(self._samples) <= k:
            scan = self.nodes[len(self._samples)].scan
            hit = scan.valid_mask() & (scan.ranges < scan.range_max)  # a return (map_export.returned_beams)
            lx, ly, lt = scan.laser_pose
            a = lt + scan.angles()[hit]
            r = scan.ranges[hit]
            direction = np.column_stack([np.cos(a), np.sin(a)])
            origin = np.array([lx, ly])
            reach = np.minimum(r - self.resolution, self.max_range)
            steps = np.arange(0.0, self.max_range, self.resolution)
            s, i = np.nonzero(steps[None, :] < reach[:, None])
            free = origin + steps[i, None] * direction[s]
            # Near the laser the beams' samples crowd one cell: one sample per half cell is the same free space.
            free = np.unique(np.round(free / (0.5 * self.resolution)), axis=0) * (0.5 * self.resolution)
            ends = origin + (r[:, None] * direction)[r <= self.max_range]
            self._samples.append((free.astype(np.float32), ends.astype(np.float32)))
        return self._samples[k]

    def candidates(self, est: FloatArray) -> list[CandidateRegion]:
        """Candidate regions at pose estimates ``est`` (one row per node, map frame)."""
        n = min(len(est), len(self.nodes))
        if n == 0:
            return []
        poses = np.ascontiguousarray(est[:n], np.float64)
        key = poses.tobytes()
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        out = self._find(poses)
        self._cache[key] = out
        if len(self._cache) > _CACHE:
            self._cache.popitem(last=False)
        return out

    def _find(self, poses: FloatArray) -> list[CandidateRegion]:
        free_pts, hit_pts = [], []
        for k, (x, y, t) in enumerate(poses):
            free, ends = self._node_samples(k)
            rot = np.array([[np.cos(t), np.sin(t)], [-np.sin(t), np.cos(t)]])
            free_pts.append(free @ rot + (x, y))
            hit_pts.append(ends @ rot + (x, y))
        free_xy, hit_xy = np.vstack(free_pts), np.vstack(hit_pts)
        res = self.resolution
        lo = np.minimum(free_xy.min(axis=0, initial=np.inf), poses[:, :2].min(axis=0)) - 2 * self.door_width
        hi = np.maximum(free_xy.max(axis=0, initial=-np.inf), poses[:, :2].max(axis=0)) + 2 * self.door_width
        shape = tuple((np.ceil((hi - lo) / res).astype(int) + 1).tolist())

        def cells(xy: FloatArray) -> NDArray[np.int64]:
            ij = np.floor((xy - lo) / res).astype(np.int64)
            keep = (ij[:, 0] >= 0) & (ij[:, 0] < shape[0]) & (ij[:, 1] >= 0) & (ij[:, 1] < shape[1])
            return ij[keep]

        def counts(xy: FloatArray) -> NDArray[np.int64]:
            ij = cells(xy)
            return np.bincount(ij[:, 0] * shape[1] + ij[:, 1], minlength=shape[0] * shape[1]).reshape(shape)

        count_free, count_hit = counts(free_xy), counts(hit_xy)
        free = (count_free > 0) & (count_hit < np.maximum(1, count_free // 4))  # map_export.occupancy_grid's rule
        half = 0.5 * self.door_width
        core = ndimage.distance_transform_edt(free) * res > half
        labels, n = ndimage.label(core)
        if n == 0:
            return []
        # Mapped space: a core piece within half a door width (and a cell) of a node, where some region's node stood.
        node_mask = np.zeros(shape, bool)
        ij = cells(poses[:, :2])
        node_mask[ij[:, 0], ij[:, 1]] = True
        near_node = ndimage.distance_transform_edt(~node_mask) * res <= half + res
        unmapped = np.setdiff1d(np.arange(1, n + 1), labels[near_node & core])
        if unmapped.size == 0:
            return []
        # Each piece grown back over the free cells within half a door width of it (the room's seen free space).
        dist, (ii, jj) = ndimage.distance_transform_edt(~core, return_indices=True)
        grown = np.where(free & (dist * res <= half + res), labels[ii, jj], 0)
        out = []
        for lab in unmapped.tolist():
            ci, cj = np.nonzero(grown == lab)
            area = len(ci) * res * res
            if area < self.min_area:
                continue
            xy = lo + (np.column_stack([ci, cj]) + 0.5) * res
            bins = np.floor(xy / self.lattice).astype(np.int64)
            bins -= bins.min(axis=0)
            _, inverse = np.unique(bins[:, 0] * (int(bins[:, 1].max()) + 1) + bins[:, 1], return_inverse=True)
            inverse = inverse.ravel()
            sums = np.zeros((int(inverse.max()) + 1, 2))
            np.add.at(sums, inverse, xy)
            points = sums / np.bincount(inverse)[:, None]
            c = xy.mean(axis=0)
            out.append(CandidateRegion(centroid=(float(c[0]), float(c[1])), area=float(area),
                                       extent=(*map(float, xy.min(axis=0)), *map(float, xy.max(axis=0))),  # type: ignore[arg-type]
                                       points=points))
        return out


def candidate_free_space(config: SemmapConfig, nodes: Sequence[Node]) -> FreeSpace | None:
    """The free space of a mapper's ``nodes`` (its evidence's list, read as it grows) with ``config``'s doorway
    width and grid, when ``language.candidate_regions`` or ``language.candidate_landmarks`` is on; None otherwise."""
    lang = config.language
    if not (lang.candidate_regions or lang.candidate_landmarks):
        return None
    return FreeSpace(nodes, door_width=config.doorways.width, resolution=lang.candidate_resolution,
                     min_area=lang.candidate_min_area, max_range=lang.candidate_max_range, lattice=lang.candidate_lattice)


@dataclass(frozen=True)
class CandidateBelief:
    """A candidate region with its own label and category beliefs: the category prior and the label factors of the
    clauses whose referent it is (word, P(Φ = 1)), no appearance (no node saw it from inside)."""

    region: CandidateRegion
    labels: tuple[tuple[str, float], ...]
    category: FloatArray  # P(C | ·) over the semantic layer's categories
    label: FloatArray  # P(Λ | ·) over its labels


def candidate_beliefs(particle: Particle, narration: Narration) -> list[CandidateBelief]:
    """Every candidate region of ``particle`` at its current pose estimates, with the label factors its live
    allocentric groundings put on it. A grounding made at earlier estimates names the candidate of that moment:
    it is the current candidate whose extent (grown by a grid cell) holds its centroid, the nearest such one. A
    candidate the robot has since entered is no candidate any more, and its clauses' mass goes to the room's
    region through re-grounding (``Narration``). Empty without ``candidate_regions`` or with a semantic layer that
    has no ``unvisited_distributions``."""
    space = narration.free_space
    unvisited = particle.semantics.unvisited_distributions
    if space is None or not narration.config.candidate_regions or unvisited is None:
        return []
    current = space.candidates(particle.est)
    factors: list[list[tuple[str, float]]] = [[] for _ in current]
    for h in narration.heard.values():
        if h.withdrawn:
            continue
        for g in h.groundings.get(particle.id, []):
            for (c, rho), word in zip(g.candidates, g.candidate_labels):
                xy = np.asarray(c.centroid)
                hits = [i for i, k in enumerate(current) if k.contains(xy, margin=space.resolution)]
                if hits:
                    i = min(hits, key=lambda i: float(np.hypot(*(np.asarray(current[i].centroid) - xy))))
                    factors[i].append((word, rho))
    out = []
    for c, labels in zip(current, factors):
        category, label = unvisited(labels)
        out.append(CandidateBelief(region=c, labels=tuple(labels), category=category, label=label))
    return out
