"""Generated worlds for loop closure (issue 18): look-alike rooms far apart, and a loop driven on drifting odometry."""

from __future__ import annotations

import math

import numpy as np
from two_room_world import RES

from mapping.events import AnyEvent, OdometryEvent
from mapping.filter.heading_check import heading_difference_deg
from mapping.geometry import between, compose
from mapping.semantic_graph import SemanticGraphMapper


class Grid:
    """An occupancy grid ``width`` × ``height`` metres (rows = y from the top) with axis-aligned walls."""

    def __init__(self, width: float, height: float) -> None:
        self.occ = np.zeros((int(height / RES), int(width / RES)), dtype=bool)

    def wall(self, x0: float, y0: float, x1: float, y1: float) -> None:
        h = self.occ.shape[0]
        r0, r1 = sorted((h - int(y1 / RES) - 1, h - int(y0 / RES) - 1))
        c0, c1 = sorted((int(x0 / RES), int(x1 / RES)))
        self.occ[r0 : r1 + 2, c0 : c1 + 2] = True

    def walls(self, *segments: tuple[float, float, float, float]) -> None:
        for segment in segments:
            self.wall(*segment)

    def box(self, x0: float, y0: float, x1: float, y1: float) -> None:
        """The four walls of the rectangle from (x0, y0) to (x1, y1)."""
        self.walls((x0, y0, x1, y0), (x0, y1, x1, y1), (x0, y0, x0, y1), (x1, y0, x1, y1))

    def room(self, x0: float, y0: float) -> None:
        """A 6 m × 5 m room with its lower-left corner at (x0, y0), a 1.2 m door in its top wall at x0 + 2.4-3.6,
        and the same furniture every time: rooms built by this are identical."""
        for dx0, dy0, dx1, dy1 in ROOM:
            self.wall(x0 + dx0, y0 + dy0, x0 + dx1, y0 + dy1)

    def room_turned(self, x0: float, y0: float) -> None:
        """The room of :meth:`room` turned by +90°: its lower-left corner at (x0, y0), 5 m × 6 m, the door in its
        left wall at y0 + 2.4-3.6 (room point (x, y) lies at (x0 + 5 − y, y0 + x))."""
        for dx0, dy0, dx1, dy1 in ROOM:
            self.wall(x0 + 5.0 - dy0, y0 + dx0, x0 + 5.0 - dy1, y0 + dx1)


#: The room of :meth:`Grid.room` in its own frame (6 m × 5 m, door in the top wall at x 2.4-3.6, furniture).
ROOM = (
    (0.0, 0.0, 6.0, 0.0), (0.0, 5.0, 2.4, 5.0), (3.6, 5.0, 6.0, 5.0), (0.0, 0.0, 0.0, 5.0), (6.0, 0.0, 6.0, 5.0),
    (1.0, 3.7, 2.0, 3.8), (4.0, 0.6, 4.1, 1.6), (4.5, 4.0, 5.5, 4.1),
)


TWIN_B = 30.0  # room B's x offset from room A


def twin_rooms() -> np.ndarray:
    """Two identical rooms (x 0.5-6.5 and 30.5-36.5, y 0.5-5.5) at the two ends of a 36 m corridor (y 5.5-7.5)
    that both open into through the same door in their top wall: what the robot sees in B is what it saw in A."""
    g = Grid(37.5, 8.5)
    g.room(0.5, 0.5)
    g.room(0.5 + TWIN_B, 0.5)
    g.walls((0.5, 7.5, 36.5, 7.5), (0.5, 5.5, 0.5, 7.5), (36.5, 5.5, 36.5, 7.5), (6.5, 5.5, 30.5, 5.5))
    for x in (10.0, 15.5, 19.0, 24.0):  # doorless recesses: the corridor is not featureless
        g.wall(x, 7.0, x + 0.3, 7.5)
    return g.occ


def twin_room_regions(region_of: list[int], at: np.ndarray) -> tuple[set[int], set[int]]:
    """The regions holding nodes inside room A and inside room B (``at``: each node's true pose; the rooms' nodes
    below the corridor, not the corridor's stretches above their doors)."""
    inside = at[:, 1] < 5.5
    a = {region_of[n] for n in np.flatnonzero(inside & (at[:, 0] < 6.5))}
    b = {region_of[n] for n in np.flatnonzero(inside & (at[:, 0] > TWIN_B))}
    return a, b


TWIN_ROOM_WALK = [(2.0, 2.0), (5.0, 2.0), (5.0, 4.0), (3.0, 4.5), (3.0, 6.5)]  # inside a room, then out its door


def twin_path() -> list[tuple[float, float]]:
    """Tour room A, walk the corridor, tour room B the same way (the waypoints of A shifted by TWIN_B)."""
    into_b = [(x + TWIN_B, y) for x, y in reversed(TWIN_ROOM_WALK)]
    again = [(x + TWIN_B, y) for x, y in TWIN_ROOM_WALK[:3]]
    return [*TWIN_ROOM_WALK, (20.0, 6.5), (3.0 + TWIN_B, 6.5), *into_b[1:], *again]


def ring_corridor() -> np.ndarray:
    """A 2 m wide corridor around a 16 m × 10 m block (outer walls 20 m × 14 m), with different clutter at each
    corner so the start is recognisable."""
    g = Grid(21.0, 15.0)
    g.box(0.5, 0.5, 20.5, 14.5)
    g.box(2.5, 2.5, 18.5, 12.5)
    g.walls(  # clutter: the start corner (lower left) gets the most
        (0.5, 1.2, 1.0, 1.2), (1.2, 2.0, 1.2, 2.5), (4.0, 0.5, 4.0, 0.9), (6.0, 0.5, 6.0, 1.0),
        (19.5, 13.5, 20.5, 13.5), (20.0, 1.0, 20.5, 1.0), (1.0, 13.8, 1.0, 14.5), (10.0, 14.0, 11.0, 14.0),
        (20.0, 7.0, 20.5, 7.0),
    )
    return g.occ


def drift(events: list[AnyEvent], *, turn_per_m: float, scale: float = 1.0) -> list[AnyEvent]:
    """The same tour with odometry that turns ``turn_per_m`` radians too much per metre and measures distances
    ``scale`` times too long (systematic errors, which no noise model averages out)."""
    out: list[AnyEvent] = []
    last_true: np.ndarray | None = None
    pose = np.zeros(3)
    for ev in events:
        if not isinstance(ev, OdometryEvent):
            out.append(ev)
            continue
        now = np.array([ev.x, ev.y, ev.theta])
        if last_true is None:
            pose = now.copy()
        else:
            rel = between(last_true, now)
            d = math.hypot(rel[0], rel[1])
            pose = compose(pose, np.array([scale * rel[0], scale * rel[1], rel[2] + turn_per_m * d]))
        last_true = now
        out.append(OdometryEvent(t=ev.t, x=float(pose[0]), y=float(pose[1]), theta=float(pose[2])))
    return out


TURNED_X, TURNED_Y = 30.5, 3.5  # room B's lower-left corner in the turned-twin world


def turned_twin_rooms() -> np.ndarray:
    """Room A (x 0.5-6.5, y 0.5-5.5, door in its top wall) and, at the far end of a 30 m corridor (y 5.5-7.5), its
    twin turned by 90° (x 30.5-35.5, y 3.5-9.5, door in its left wall, facing the corridor): inside B the robot sees
    what it saw in A, turned, as ACES's square of look-alike corridors does."""
    g = Grid(36.5, 10.5)
    g.room(0.5, 0.5)
    g.room_turned(TURNED_X, TURNED_Y)
    g.walls((0.5, 7.5, 30.5, 7.5), (0.5, 5.5, 0.5, 7.5), (6.5, 5.5, 30.5, 5.5))
    for x in (10.0, 15.5, 19.0, 24.0):  # doorless recesses: the corridor is not featureless
        g.wall(x, 7.0, x + 0.3, 7.5)
    return g.occ


def turned_twin_path() -> list[tuple[float, float]]:
    """Tour room A, walk the corridor, tour room B the same way turned (A's waypoints in B's turned frame), and
    walk B's first waypoints again: a true revisit inside B."""

    def in_b(x: float, y: float) -> tuple[float, float]:
        return (TURNED_X + 5.0 - (y - 0.5), TURNED_Y + (x - 0.5))

    into_b = [in_b(x, y) for x, y in reversed(TWIN_ROOM_WALK)]
    again = [in_b(x, y) for x, y in TWIN_ROOM_WALK[:3]]
    return [*TWIN_ROOM_WALK, (20.0, 6.5), into_b[0], *into_b[1:], *again]


def turned_joins(mapper: SemanticGraphMapper, at: np.ndarray) -> list[bool]:
    """Per particle: a constraint joins room A and room B of the turned-twin world with a heading more than 45° from
    the true relative heading of its two nodes (the turned look-alike; a look-alike in position only is not this)."""
    in_a, in_b = at[:, 0] < 6.5, at[:, 0] > TURNED_X
    out = []
    for p in mapper.particles:
        turned = False
        for f in (f for f in p.poses.factors if f.kind == "constraint"):
            a, b = f.keys
            if (in_a[a] and in_b[b]) or (in_b[a] and in_a[b]):
                turned |= heading_difference_deg(f.measurement, between(at[a], at[b])) > 45.0
        out.append(turned)
    return out
