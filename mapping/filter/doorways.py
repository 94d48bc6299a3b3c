"""Doorways as evidence for region allocation: the narrowest passage the robot drove through between two nodes.

A room is entered through a door: the free space narrows to the door's width where the robot passes it, while
two parts of one corridor or one open room are joined by a passage as wide as the space itself. Each scan gives
the lateral clearance at the laser: the free width across the robot's heading, from the scan's own points in a
thin slab across the laser (``|x − x_laser| ≤ slab``, base frame), nearest point on the left plus nearest on the
right (infinite when a side has none: open space). A node keeps the clearance of its own scan and the narrowest of the scans taken after it until the next node, so
the passage of the stretch from node ``n`` to ``n + 1`` is ``min(after[n], own[n + 1])``.

The bisection (:func:`mapping.filter.regions.cut_alpha`) reads :meth:`Passages.cut_kind` of a proposed cut, from
the stretches where the robot's path crosses from one side to the other (consecutive nodes on different sides),
the merge (:mod:`mapping.filter.merge`) reads :meth:`Passages.crossing` of two regions, ``regions.uniform_alpha``
reads :meth:`Passages.uniformity` of a cut, ``merge.uniform_hall`` reads :meth:`Passages.hall_width` of two
regions, the excursion cut (:func:`mapping.filter.regions.excursion_cut`) reads :meth:`Passages.excursions`
of a region, and the door-stay cut (:func:`mapping.filter.regions.door_stay_cut`) :meth:`Passages.past_door`.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from typing import Literal

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Kind = Literal["door", "open"]


def lateral_clearance(points: FloatArray, laser_x: float, *, slab: float) -> float:
    """Free width across the heading at the laser: nearest point left plus nearest right within the slab
    ``|x − laser_x| ≤ slab`` (base frame, x forward); ``inf`` when a side has no point in the slab."""
    if len(points) == 0:
        return math.inf
    near = np.abs(points[:, 0] - laser_x) <= slab
    y = points[near, 1]
    left, right = y[y > 0.0], y[y < 0.0]
    if len(left) == 0 or len(right) == 0:
        return math.inf
    return float(left.min() - right.max())


class Passages:
    """Per node, the lateral clearance of its own scan and the narrowest of the scans taken after it (until the
    next node); the passage of each stretch of the path and the doorway evidence of a cut."""

    def __init__(self, *, slab: float) -> None:
        self.slab = slab
        self.own: list[float] = []
        self.after: list[float] = []

    def add_scan(self, node: int, points: FloatArray, laser_x: float) -> None:
        """One posed scan of ``node`` (the latest node when it was taken), points in the base frame; the first
        scan of a node is its own."""
        w = lateral_clearance(points, laser_x, slab=self.slab)
        if node == len(self.own):
            self.own.append(w)
            self.after.append(math.inf)
        elif w < self.after[node]:
            self.after[node] = w

    def passage(self, n: int) -> float:
        """Narrowest clearance on the stretch from node ``n`` to node ``n + 1`` (the scans after ``n`` and
        ``n + 1``'s own); ``inf`` outside the nodes seen so far."""
        if n < 0 or n + 1 >= len(self.own):
            return math.inf
        return min(self.after[n], self.own[n + 1])

    def cut_kind(self, members: Collection[int], older: Collection[int], *, door_width: float) -> Kind | None:
        """Doorway evidence of the cut of ``members`` into ``older`` and the rest, from the stretches where the
        path crosses between the sides (consecutive nodes on different sides).

        ``"open"``: a crossing with no doorway (a passage narrower than ``door_width``) on it or on the stretch
        either side of it (a cut a node off a door is not an open one); ``"door"``: every crossing is itself a
        doorway and no doorway lies inside either side (the cut follows the region's doorways: a corridor cut
        beside a briefly entered room, with the room on one side, keeps the room's second passage through its
        door inside); None otherwise (no crossing, or no evidence either way)."""
        side = set(older)
        have = set(members)
        crossed = inner = False
        exact = True
        for n in have:
            m = n + 1
            if m not in have:
                continue
            narrow = self.passage(n) < door_width
            if (n in side) != (m in side):
                crossed = True
                if not narrow and min(self.passage(n - 1), self.passage(m)) >= door_width:
                    return "open"
                exact = exact and narrow
            elif narrow:
                inner = True
        return "door" if crossed and exact and not inner else None

    def crossing(self, members: Collection[int], older: Collection[int]) -> float | None:
        """The widest passage over the stretches where the path crosses between ``older`` and the rest of
        ``members`` (consecutive nodes on different sides); None without a crossing."""
        widths = self._crossings(members, older)
        return max(widths) if widths else None

    def narrowest_crossing(self, members: Collection[int], older: Collection[int]) -> float | None:
        """The narrowest passage over the stretches where the path crosses between ``older`` and the rest of
        ``members``; None without a crossing."""
        widths = self._crossings(members, older)
        return min(widths) if widths else None

    def _crossings(self, members: Collection[int], older: Collection[int]) -> list[float]:
        side = set(older)
        have = set(members)
        return [self.passage(n) for n in have if n + 1 in have and (n in side) != (n + 1 in side)]

    def uniformity(
        self, members: Collection[int], older: Collection[int], *, door_width: float, reach: int
    ) -> float | None:
        """How much the path's width changes at the cut of ``members`` into ``older`` and the rest: over the
        crossings (consecutive nodes on different sides), the largest ``|ln(p / w)|`` between a crossing's passage
        ``w`` and the passages ``p`` of the up to ``reach`` stretches of path before it on the first node's side
        and after it on the second's (consecutive nodes of one side). 0 when the space goes on through the cut
        as wide as it is either side (a hall, a corridor); ``inf`` when a crossing is a doorway (narrower than
        ``door_width``) or has no stretch on one side; None without a crossing. Two infinite widths (no wall
        within the slab on a side either way) count as equal."""
        side = set(older)
        have = set(members)
        worst: float | None = None
        for n in sorted(have):
            m = n + 1
            if m not in have or (n in side) == (m in side):
                continue
            w = self.passage(n)
            if w < door_width:
                return math.inf
            before = self._run(have, side, n, -1, reach)
            after = self._run(have, side, m, +1, reach)
            if not before or not after:
                return math.inf
            change = max(_log_ratio(self.passage(k), w) for k in (*before, *after))
            worst = change if worst is None else max(worst, change)
        return worst

    def hall_width(
        self, members: Collection[int], *, door_width: float, ratio: float, share: float, min_stretches: int
    ) -> float | None:
        """The width of the hall or corridor a region's path runs along: the median passage of the stretches
        between its consecutive nodes, when at least ``min_stretches`` of them are finite, the median is no
        doorway (at least ``door_width``) and a ``share`` of the stretches lies within a factor ``ratio`` of it
        (the space is as wide all along; the ends where the path turns through a door or into a room may
        differ); None otherwise (a room, open space, too short a path)."""
        have = set(members)
        widths = [self.passage(n) for n in have if n + 1 in have]
        finite = [w for w in widths if math.isfinite(w)]
        if len(finite) < min_stretches:
            return None
        width = float(np.median(finite))
        if width < door_width:
            return None
        near = sum(1 for w in widths if _log_ratio(w, width) <= math.log(ratio))
        return width if near >= share * len(widths) else None

    @staticmethod
    def _run(have: set[int], side: set[int], start: int, step: int, reach: int) -> list[int]:
        """The up to ``reach`` stretches (by their first node) of consecutive nodes of ``have`` on ``start``'s side
        of ``side``, going from ``start`` backwards (``step = -1``) or forwards (``+1``)."""
        out: list[int] = []
        inside = start in side
        k = start
        while len(out) < reach:
            j = k + step
            if j not in have or (j in side) != inside:
                break
            out.append(min(k, j))
            k = j
        return out

    def excursions(
        self, members: Collection[int], xy: FloatArray, *, door_width: float, door_distance: float,
        min_nodes: int, max_nodes: int,
    ) -> list[list[int]]:
        """Short excursions through one doorway: runs of consecutive nodes ``a..b`` of ``members``, ``min_nodes``
        to ``max_nodes`` long, entered through a doorway (the stretch from ``a − 1``) and left through a doorway (the
        stretch to ``b + 1``, a node of ``members``: the robot came back into the region), with no doorway between,
        where the two doorways lie within ``door_distance`` of each other (midpoints of the stretches in ``xy``,
        the nodes' positions ``(n, 2)``) and were passed in opposite directions: the robot went into a room and came
        back out by the door it went in by. (Two doors facing each other across a corridor are passed in one
        direction by a path that leaves one room and enters the other.)
        Oldest first."""
        have = set(members)
        doors = sorted(m - 1 for m in have if self.passage(m - 1) < door_width)
        out = []
        for d1, d2 in zip(doors, doors[1:]):
            run = list(range(d1 + 1, d2 + 1))
            if not min_nodes <= len(run) <= max_nodes or d2 + 1 not in have or not have.issuperset(run):
                continue
            if back_through(xy, d1, d2, door_distance=door_distance):
                out.append(run)
        return out


    def past_door(self, newest: int, *, door_width: float) -> bool:
        """Whether ``newest`` lies just past a doorway: the stretch into it is narrower than ``door_width`` and
        the stretch before that is not (the robot came from a place wider than a door; in a narrow corridor every
        stretch is narrow), or the two stretches into it are narrow and the one before them is not (the node
        before it stood in the door)."""
        if self.passage(newest - 1) >= door_width:
            return False
        if self.passage(newest - 2) >= door_width:
            return newest >= 2
        return newest >= 3 and self.passage(newest - 3) >= door_width


def back_through(xy: FloatArray, d1: int, d2: int, *, door_distance: float) -> bool:
    """Whether the stretch ``d2 → d2 + 1`` goes back out through the doorway the stretch ``d1 → d1 + 1`` went in
    by: their midpoints (``xy`` the nodes' positions ``(n, 2)``) lie within ``door_distance`` of each other and the
    two were passed in opposite directions (two doors facing each other across a corridor are passed in one
    direction by a path that leaves one room and enters the other)."""
    enter = 0.5 * (xy[d1] + xy[d1 + 1])
    leave = 0.5 * (xy[d2] + xy[d2 + 1])
    back = float(np.dot(xy[d1 + 1] - xy[d1], xy[d2 + 1] - xy[d2])) < 0.0
    return back and float(np.hypot(*(enter - leave))) <= door_distance


def _log_ratio(a: float, b: float) -> float:
    """``|ln(a / b)|`` of two widths, 0 when both are infinite, inf when one is."""
    if math.isinf(a) or math.isinf(b):
        return 0.0 if a == b else math.inf
    return abs(math.log(a / b))
