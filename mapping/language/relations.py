"""Geometric relation models p(relation | figure region, landmark region, robot pose) (ICRA 2014 §IV-C.2).

The paper grounds allocentric clauses with the G³ framework (Tellex et al. 2011) but gives no
features or parameters, and G³'s relation factors were learned from a corpus we do not have. These
are closed-form stand-ins built from the same kind of features (distances normalised by region
size, principal axes of a landmark, the viewer's bearing; see ``shared/research/language-grounding.md``
§1-2): each returns a score in [0, 1] for every candidate figure region at once. Regions are sets of
trajectory nodes (the robot's positions, §III-A), so a room is represented by where the robot stood
in it; distances therefore carry a slack of :data:`ROOM_RADIUS`. Deviations: "past", "through" and
"around" use the straight line from the robot, not a route through the topology; "around" has no
visibility test (no occupancy map here) and only asks for a figure off the line of sight and near.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

FloatArray = NDArray[np.float64]

ROOM_RADIUS = 1.0  # m: a room extends about this far beyond the nodes the robot left in it
NEAR_TAU = 3.0  # m: near = exp(-(gap/τ)²)
NEXT_TO_GAP = 2.0  # m: gaps below this look like a shared wall or door
FAR_FROM = 10.0  # m: centroid distance where "far from" reaches 1/2
ROBOT_RANGE = 12.0  # m: projective relations about the robot fade beyond this (the guide's range)
DOWN_MIN = 3.0  # m: "down the hall" starts this far along the hall from the robot
END_MARGIN = 2.5  # m: "at the end of" within this of an end of the hall's node extent
BETWEEN_OFF = 2.5  # m: lateral tolerance of "between"
HALL_ELONGATION = 2.0
DOOR_BAND = 0.5  # m: a figure's nodes this close to its closest distance to a corridor make up its front  # ratio of principal lengths above which a region reads as a corridor


def _sig(x: FloatArray | float) -> FloatArray:
    return 1.0 / (1.0 + np.exp(-np.clip(np.asarray(x, dtype=np.float64), -500.0, 500.0)))


def _wrap(a: FloatArray) -> FloatArray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _membership(angle: FloatArray, centre: float) -> FloatArray:
    """Bloch's directional membership max(0, 1 − 2|angle − centre|/π), here with a π/3 half-width."""
    return np.clip(1.0 - np.abs(_wrap(angle - centre)) / (np.pi / 3.0), 0.0, 1.0)


@dataclass(frozen=True)
class Shape:
    """One region's nodes ``(n, 2)`` and their principal axes."""

    xy: FloatArray
    centroid: FloatArray
    axis: FloatArray  # unit major axis u₁
    normal: FloatArray  # unit minor axis u₂
    length: float  # extent of the nodes along u₁ (m)
    width: float  # extent along u₂ plus 2·ROOM_RADIUS (m)
    elongation: float

    @classmethod
    def of(cls, xy: FloatArray) -> Shape:
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        c = xy.mean(axis=0)
        if len(xy) >= 2:
            vals, vecs = np.linalg.eigh(np.cov((xy - c).T) + 1e-9 * np.eye(2))
            u = vecs[:, 1]
        else:
            u = np.array([1.0, 0.0])
        n = np.array([-u[1], u[0]])
        s, o = (xy - c) @ u, (xy - c) @ n
        length = float(s.max() - s.min()) if len(xy) else 0.0
        width = float(o.max() - o.min()) + 2.0 * ROOM_RADIUS
        return cls(xy, c, u, n, length, width, (length + 2.0 * ROOM_RADIUS) / width)

    @cached_property
    def tree(self) -> cKDTree:
        """k-d tree of the nodes (built once per shape: one landmark is scored against many figures)."""
        return cKDTree(self.xy)

    @classmethod
    def point(cls, p: FloatArray) -> Shape:
        return cls.of(np.asarray(p, dtype=np.float64)[None, :2])


@dataclass(frozen=True)
class Figures:
    """Candidate figure regions, flattened for vectorised scores: ``centroids (K, 2)``; ``xy (M, 2)`` all
    their nodes, region k's nodes at ``xy[starts[k]:starts[k + 1]]``."""

    centroids: FloatArray
    xy: FloatArray
    starts: NDArray[np.int64]

    @classmethod
    def of(cls, shapes: list[FloatArray]) -> Figures:
        arrs = [np.asarray(a, dtype=np.float64).reshape(-1, 2) for a in shapes]
        sizes = np.array([len(a) for a in arrs], dtype=np.int64)
        xy = np.concatenate(arrs)
        starts = np.concatenate([[0], np.cumsum(sizes)])
        return cls(np.add.reduceat(xy, starts[:-1], axis=0) / sizes[:, None], xy, starts)

    def __len__(self) -> int:
        return len(self.centroids)

    def per_region_min(self, values: FloatArray) -> FloatArray:
        return np.minimum.reduceat(values, self.starts[:-1])

    def per_region_max(self, values: FloatArray) -> FloatArray:
        return np.maximum.reduceat(values, self.starts[:-1])

    def per_region_mean(self, values: FloatArray) -> FloatArray:
        return np.add.reduceat(values, self.starts[:-1]) / np.diff(self.starts)

    def doors(self, h: Shape) -> FloatArray:
        """``(K, 2)``: where each figure opens onto corridor ``h``. Its front is the mean of its nodes closest to
        ``h`` (within DOOR_BAND of its closest distance: the middle of a room's front, not one corner); the door
        is where the line from the corridor's axis to that front crosses the corridor's edge, ROOM_RADIUS off
        the axis (the corridor's nodes are its centre line). The robot crossed the doorway there, so this, not
        the centroid, is what "past", "between", "down" and "at the end of" are about (a room's centroid sits
        metres off the corridor, its door on it; the simulator's truth uses doors)."""
        d, _ = h.tree.query(self.xy)
        front = d <= np.repeat(self.per_region_min(d), np.diff(self.starts)) + DOOR_BAND
        pts = np.add.reduceat(self.xy * front[:, None], self.starts[:-1], axis=0)
        pts = pts / np.add.reduceat(front, self.starts[:-1])[:, None]
        off = (pts - h.centroid) @ h.normal
        return pts - np.outer(off - np.clip(off, -ROOM_RADIUS, ROOM_RADIUS), h.normal)

    def gap(self, lm: Shape) -> FloatArray:
        """Distance between each figure's nodes and the landmark's nodes, less both room radii (≥ 0)."""
        d, _ = lm.tree.query(self.xy)  # nearest landmark node of every figure node
        return np.maximum(self.per_region_min(d) - 2.0 * ROOM_RADIUS, 0.0)


def near(f: Figures, lm: Shape) -> FloatArray:
    return np.exp(-((f.gap(lm) / NEAR_TAU) ** 2))


def far_from(f: Figures, lm: Shape) -> FloatArray:
    return _sig((np.linalg.norm(f.centroids - lm.centroid, axis=1) - FAR_FROM) / 2.0)


def next_to(f: Figures, lm: Shape, adjacent: NDArray[np.bool_]) -> FloatArray:
    """Adjacent in the region graph (the robot walked from one into the other) or a wall-thin gap."""
    geometric = _sig(2.0 * (NEXT_TO_GAP - f.gap(lm)))
    return np.maximum(0.9 * adjacent.astype(np.float64), 0.6 * geometric)


def _robot_bearing(f: Figures, viewer: FloatArray) -> tuple[FloatArray, FloatArray]:
    v = f.xy - viewer[:2]
    return _wrap(np.arctan2(v[:, 1], v[:, 0]) - viewer[2]), np.linalg.norm(f.centroids - viewer[:2], axis=1)


PROJECTIVE_ANGLE = {"in_front_of": 0.0, "left_of": np.pi / 2, "behind": np.pi, "right_of": -np.pi / 2}


def projective_robot(f: Figures, viewer: FloatArray, relation: str) -> FloatArray:
    """"on the left", "behind us": node bearings in the robot frame, averaged per region (Bloch's average)."""
    bearing, dist = _robot_bearing(f, viewer)
    mu = f.per_region_mean(_membership(bearing, PROJECTIVE_ANGLE[relation]))
    return mu * _sig((ROBOT_RANGE - dist) / 1.5)


def projective_landmark(f: Figures, lm: Shape, viewer: FloatArray, relation: str) -> FloatArray:
    """"left of the kitchen": the relative frame of a viewer facing the landmark (G³ rotates AVS by θ)."""
    d = lm.centroid - viewer[:2]
    facing = math.atan2(d[1], d[0]) if np.linalg.norm(d) > 1e-6 else float(viewer[2])
    v = f.centroids - lm.centroid
    ang = _wrap(np.arctan2(v[:, 1], v[:, 0]) - facing)
    # behind the landmark = beyond it from the viewer (angle 0 in the facing frame); in front = towards the viewer
    centre = {"behind": 0.0, "in_front_of": np.pi, "left_of": np.pi / 2, "right_of": -np.pi / 2}[relation]
    return _membership(ang, centre) * np.exp(-((f.gap(lm) / (2 * NEAR_TAU)) ** 2))


def _hall_frame(f: Figures, h: Shape) -> tuple[FloatArray, FloatArray]:
    rel = f.centroids - h.centroid
    return rel @ h.axis, rel @ h.normal


def _part_of(f: Figures, h: Shape) -> NDArray[np.bool_]:
    """Figures that are pieces of corridor ``h`` itself (every node within CHAIN_LATERAL of its axis line and
    touching it): the corridor a relation is measured along is its reference object, not one of its figures."""
    lateral = f.per_region_max(np.abs((f.xy - h.centroid) @ h.normal))
    return (lateral <= CHAIN_LATERAL) & (f.gap(h) <= 0.0)


def _door_along(f: Figures, h: Shape) -> FloatArray:
    """Position of each figure's door (:meth:`Figures.doors`) along corridor ``h``'s axis, from its centre."""
    return (f.doors(h) - h.centroid) @ h.axis


def corridor_likeness(h: Shape) -> float:
    return float(_sig(3.0 * (h.elongation - HALL_ELONGATION)))


CHAIN_LATERAL = 1.2  # m: a corridor piece continues a hall when all its nodes lie this close to the hall's axis line
CHAIN_GAP = 2.0  # m: ... and it is this close to the hall's nodes (the region graph split one corridor)


def corridor_chain(hall: Shape, others: list[Shape]) -> list[int]:
    """Indices of ``others`` that continue ``hall`` along its axis: the segmentation often cuts one corridor into
    several regions, and "the end of the hall" or "down the hall" mean the corridor's, not the piece's. A piece
    continues the hall when every node of it lies within CHAIN_LATERAL of the hall's axis line and it is within
    CHAIN_GAP of the hall or of a piece already in the chain (grown transitively). Only geometry: a room's nodes
    reach ≥ 2 m into it from the corridor, so a room is not a piece. The hall must itself be corridor-like."""
    if corridor_likeness(hall) < 0.5:
        return []
    chain: list[int] = []
    members = [hall]
    for _ in range(len(others)):
        grown = False
        for i, g in enumerate(others):
            if i in chain or len(g.xy) == 0:
                continue
            lateral = np.abs((g.xy - hall.centroid) @ hall.normal)
            if lateral.max() > CHAIN_LATERAL:
                continue
            gap = min(float(m.tree.query(g.xy)[0].min()) for m in members)
            if gap <= CHAIN_GAP:
                chain.append(i)
                members.append(g)
                grown = True
        if not grown:
            break
    return chain


def corridor_shape(hall: Shape, pieces: list[Shape]) -> Shape:
    """The hall with its continuing pieces: their nodes together, the hall's own axis kept (they are collinear)."""
    if not pieces:
        return hall
    xy = np.concatenate([hall.xy, *[g.xy for g in pieces]])
    s, o = (xy - hall.centroid) @ hall.axis, (xy - hall.centroid) @ hall.normal
    mid = hall.centroid + hall.axis * 0.5 * (s.max() + s.min())
    length = float(s.max() - s.min())
    width = float(o.max() - o.min()) + 2.0 * ROOM_RADIUS
    return Shape(xy, mid, hall.axis, hall.normal, length, width, (length + 2.0 * ROOM_RADIUS) / width)


def down(f: Figures, hall: Shape, viewer: FloatArray, *, doors: bool = True) -> FloatArray:
    """"down the hall": beside the hall, its door within the hall's extent and ≥ DOWN_MIN along it from the
    robot (either way). ``doors=False``: the figures' centroids instead (the model before doors)."""
    s = _door_along(f, hall) if doors else _hall_frame(f, hall)[0]
    s_robot = float((viewer[:2] - hall.centroid) @ hall.axis)
    along = _sig(2.0 * (np.abs(s - s_robot) - DOWN_MIN))
    inside = _sig(2.0 * (hall.length / 2.0 + END_MARGIN - np.abs(s)))
    robot_at_hall = 0.3 + 0.7 * float(np.exp(-((max(0.0, float(Figures.of([viewer[None, :2]]).gap(hall)[0])) / NEAR_TAU) ** 2)))
    return corridor_likeness(hall) * along * inside * near(f, hall) * robot_at_hall


def at_end_of(f: Figures, hall: Shape, *, doors: bool = True) -> FloatArray:
    """Its door (``doors=False``: centroid) within END_MARGIN of an end of the hall's extent, and near the hall."""
    s = _door_along(f, hall) if doors else _hall_frame(f, hall)[0]
    short = np.maximum(hall.length / 2.0 - END_MARGIN - np.abs(s), 0.0)
    return corridor_likeness(hall) * np.exp(-((short / 2.0) ** 2)) * near(f, hall)


def across_from(f: Figures, lm: Shape, halls: list[tuple[Shape, float]], *, doors: bool = True) -> FloatArray:
    """Opposite sides of a corridor, about level along it (slimd "across": crossing the hall transversally).
    ``halls`` are candidate corridors with their weight (p(category = hallway))."""
    best = np.zeros(len(f))
    for h, w in halls:
        _, o_f = _hall_frame(f, h)
        o_l = float((lm.centroid - h.centroid) @ h.normal)
        opposite = _sig(-4.0 * o_f * o_l / max(h.width, 1.0) ** 2)
        # level along the hall at the doors (two rooms face each other through their doorways)
        if doors:
            s_f = _door_along(f, h)
            s_l = float(_door_along(Figures.of([lm.xy]), h)[0])
        else:
            s_f = _hall_frame(f, h)[0]
            s_l = float((lm.centroid - h.centroid) @ h.axis)
        level = np.exp(-(((s_f - s_l) / 3.0) ** 2))
        both_near = near(f, h) * float(np.exp(-((Figures.of([lm.xy]).gap(h)[0] / NEAR_TAU) ** 2)))
        fit = w * corridor_likeness(h) * opposite * level * both_near
        best = np.maximum(best, np.where(_part_of(f, h), 0.0, fit) if doors else fit)
    return best


def across(f: Figures, hall: Shape, viewer: FloatArray) -> FloatArray:
    """"across the hall": on the far side of the corridor from the robot, about level with it."""
    s_f, o_f = _hall_frame(f, hall)
    o_v = float((viewer[:2] - hall.centroid) @ hall.normal)
    s_v = float((viewer[:2] - hall.centroid) @ hall.axis)
    # A robot on the hall's axis has no side: both sides are equally "across" (a fixed sign here would
    # depend on the arbitrary orientation of the eigenvector).
    far_side = _sig(-4.0 * o_f * (o_v if abs(o_v) > 0.3 else 0.0) / max(hall.width, 1.0) ** 2)
    return far_side * np.exp(-(((s_f - s_v) / 4.0) ** 2)) * near(f, hall)


def past(f: Figures, lm: Shape, viewer: FloatArray, corridor: Shape | None = None) -> FloatArray:
    """Beyond the landmark on the same bearing from the robot, the landmark ahead (slimd "past"). With the
    corridor the robot stands in, bearings and distances are those of the doors onto it (walking down the
    corridor one passes the landmark's door, then the figure's); else of the centroids."""
    on_corridor = np.zeros(len(f), bool)
    if corridor is not None:
        v_l = Figures.of([lm.xy]).doors(corridor)[0] - viewer[:2]
        v_f = f.doors(corridor) - viewer[:2]
        on_corridor = _part_of(f, corridor)
    else:
        v_l = lm.centroid - viewer[:2]
        v_f = f.centroids - viewer[:2]
    b_l = math.atan2(v_l[1], v_l[0])
    ahead = float(np.clip(math.cos(b_l - viewer[2]), 0.0, 1.0)) ** 0.5
    spread = np.abs(_wrap(np.arctan2(v_f[:, 1], v_f[:, 0]) - b_l))
    further = np.linalg.norm(v_f, axis=1) - np.linalg.norm(v_l)
    return np.where(on_corridor, 0.0, ahead * np.exp(-((spread / 0.45) ** 2)) * _sig(2.0 * (further - 1.0)))


def through(f: Figures, lm: Shape, viewer: FloatArray, adjacent: NDArray[np.bool_]) -> FloatArray:
    """Reached from the robot by crossing the landmark: adjacent to it, further than it and on about the
    same bearing (the topological route robot → landmark → figure, without a path search)."""
    v_l = lm.centroid - viewer[:2]
    v_f = f.centroids - viewer[:2]
    spread = np.abs(_wrap(np.arctan2(v_f[:, 1], v_f[:, 0]) - math.atan2(v_l[1], v_l[0])))
    further = _sig(2.0 * (np.linalg.norm(v_f, axis=1) - np.linalg.norm(v_l) - 1.0))
    return (0.2 + 0.8 * adjacent) * further * np.exp(-((spread / 0.8) ** 2))


def _between_points(p: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    ab = b - a
    L = max(float(np.linalg.norm(ab)), 1e-6)
    rel = p - a
    t = rel @ ab / L**2
    off = np.abs(rel[:, 0] * ab[1] - rel[:, 1] * ab[0]) / L
    return _sig(30.0 * (t - 0.1)) * _sig(30.0 * (0.9 - t)) * np.exp(-((off / BETWEEN_OFF) ** 2))


def between(f: Figures, a: Shape, b: Shape, halls: list[tuple[Shape, float]] = ()) -> FloatArray:  # type: ignore[assignment]
    """On the segment between the two landmarks. With candidate corridors ``halls`` (shape, P(hallway)) it is
    measured along the corridor the three share: the positions of their doors on its axis (rooms on both
    sides of a hall: their doors line up along it, their centroids do not; across it the corridor is one
    place), max over corridors, each × all three near it; else on the centroids' segment."""
    if not halls:
        return _between_points(f.centroids, a.centroid, b.centroid)
    best = np.zeros(len(f))
    lms = Figures.of([a.xy, b.xy])
    for h, w in halls:
        s_a, s_b = _door_along(lms, h)
        span = s_b - s_a
        if abs(span) < 1e-6:
            continue
        t = (_door_along(f, h) - s_a) / span
        inside = _sig(30.0 * (t - 0.1)) * _sig(30.0 * (0.9 - t))
        lm_near = float(np.prod(np.exp(-((lms.gap(h) / NEAR_TAU) ** 2))))
        fit = w * corridor_likeness(h) * lm_near * near(f, h) * inside
        best = np.maximum(best, np.where(_part_of(f, h), 0.0, fit))
    return best


def around(f: Figures, lm: Shape, viewer: FloatArray) -> FloatArray:
    """Near the landmark and off the robot's line of sight ahead (no visibility test: see module doc)."""
    bearing, dist = _robot_bearing(f, viewer)
    off_axis = 1.0 - f.per_region_mean(_membership(bearing, 0.0))
    return near(f, lm) * off_axis * _sig((ROBOT_RANGE - dist) / 1.5)


def inside(f: Figures, lm: Shape, same: NDArray[np.bool_]) -> FloatArray:
    """Share of the figure's nodes within a room radius of the landmark's nodes; the landmark itself is 1."""
    d = np.sqrt(((f.xy[:, None, :] - lm.xy[None, :, :]) ** 2).sum(axis=2)).min(axis=1)
    return np.maximum(f.per_region_mean((d <= ROOM_RADIUS).astype(np.float64)), same.astype(np.float64))


def score(
    relation: str,
    figures: Figures,
    landmarks: list[Shape | None],
    viewer: FloatArray,
    *,
    adjacent: NDArray[np.bool_] | None = None,
    halls: list[tuple[Shape, float]] = (),  # type: ignore[assignment]
    same: NDArray[np.bool_] | None = None,
    corridor: Shape | None = None,
    robot_corridor: Shape | None = None,
    doors: bool = True,
) -> FloatArray:
    """p(relation | each figure, landmark(s), robot pose ``(x, y, θ)``), ``(K,)``. A landmark ``None`` is the
    robot: projective relations then use the robot frame, other relations the robot's position.
    ``adjacent``/``same``: figure k is region-graph adjacent to / identical with the (first) landmark.
    ``corridor``: the first landmark with the corridor pieces that continue it (:func:`corridor_shape`), used
    by "down" and "at the end of" in its place (mark the pieces in ``same``). ``robot_corridor``: the corridor
    the robot stands in, for "past" (doors onto it). ``halls`` also serve "between" (doors onto the shared
    corridor). ``doors=False``: "down", "at the end of", "across from" from the figures' centroids (ablation)."""
    k = len(figures)
    adjacent = np.zeros(k, bool) if adjacent is None else adjacent
    same = np.zeros(k, bool) if same is None else same
    lm = landmarks[0] if landmarks else None
    if relation in PROJECTIVE_ANGLE and lm is None:
        out = projective_robot(figures, viewer, relation)
    else:
        lm = lm if lm is not None else Shape.point(viewer)
        if relation in PROJECTIVE_ANGLE:
            out = projective_landmark(figures, lm, viewer, relation)
        elif relation == "near":
            out = near(figures, lm)
        elif relation == "far_from":
            out = far_from(figures, lm)
        elif relation == "next_to":
            out = next_to(figures, lm, adjacent)
        elif relation == "across_from":
            out = across_from(figures, lm, list(halls), doors=doors)
        elif relation == "across":
            out = across(figures, lm, viewer)
        elif relation == "down":
            out = down(figures, corridor or lm, viewer, doors=doors)
        elif relation == "at_end_of":
            out = at_end_of(figures, corridor or lm, doors=doors)
        elif relation == "past":
            out = past(figures, lm, viewer, robot_corridor)
        elif relation == "through":
            out = through(figures, lm, viewer, adjacent)
        elif relation == "between":
            second = landmarks[1] if len(landmarks) > 1 and landmarks[1] is not None else Shape.point(viewer)
            out = between(figures, lm, second, list(halls))
        elif relation == "around":
            out = around(figures, lm, viewer)
        elif relation == "in":
            return inside(figures, lm, same)
        else:
            raise ValueError(f"unknown relation {relation!r}")
    # A region is never related to itself (except "in").
    return np.where(same, 0.0, out)
