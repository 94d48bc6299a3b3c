"""Co-visibility of topology nodes: an alternative similarity for region bisection (§IV-A.1).

The paper's similarity is the laser point overlap of two nodes' scans (:mod:`mapping.filter.laser_overlap`).
With a forward-facing 180° laser the scans taken entering a room (facing its far wall) and leaving it
(facing its door) share few points, so the normalised cut often runs through the middle of a room
visit and each half joins the corridor beside it. Two places of one room do see each other, though:
node ``j``'s position lies inside the free space swept by ``i``'s beams (or the other way round), while
across a doorway only the few nodes in line with the door do. This is the visibility criterion of
spectral topological mapping (Brunskill, Kollar and Roy, IROS 2007; Zivkovic et al. 2005), applied to
the paper's node graph:

    v(i→j) = 1  if j's position, seen from node i, falls within i's field of view and closer than
               the return of the beam at that bearing (less ``margin``), else 0;
    S_ij   = max(v(i→j), v(j→i))                     (either node sees the other)

A beam with no return (dropout or out of range) sees up to ``open_range``. The test uses the raw
ranges of the node's own scan in the laser frame (``laser_pose`` applied), so it costs one
``searchsorted`` per pair.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mapping.events import ScanEvent
from mapping.geometry import relative_xy

FloatArray = NDArray[np.float64]


class NodeView:
    """A node's beams as (bearing, free range) in the laser frame, bearings increasing."""

    __slots__ = ("laser_pose", "bearings", "free", "returned", "step", "full_circle")

    def __init__(self, scan: ScanEvent, *, open_range: float) -> None:
        ranges = np.asarray(scan.ranges, dtype=float)
        bearings = scan.angle_min + scan.angle_increment * np.arange(len(ranges))
        valid = np.isfinite(ranges) & (ranges >= scan.range_min) & (ranges < scan.range_max)
        free = np.where(valid, ranges, open_range)
        order = np.argsort(bearings, kind="stable")
        self.laser_pose: FloatArray = np.asarray(scan.laser_pose, dtype=float)
        self.bearings: FloatArray = bearings[order]
        self.free: FloatArray = free[order]
        self.returned: NDArray[np.bool_] = valid[order]  # the beam has a return (else its free range is open_range)
        self.step = abs(float(scan.angle_increment)) or 1e-3
        # A 360° scan has no edge of its field of view: its first and last beams are neighbours.
        self.full_circle = len(self.bearings) > 1 and float(self.bearings[-1] - self.bearings[0]) + 1.5 * self.step >= 2 * math.pi

    def sees(
        self, xy: ArrayLike, *, margin: float, min_aperture: float = 0.0, narrow_aperture: float = 0.0,
        clearance: float = 0.0, narrowing: float = math.inf, narrow_returns: bool = False,
        corridor: float = math.inf,
    ) -> bool:
        """Whether the point ``xy`` (in this node's base frame) lies in the free space of its beams, seen
        through an opening at least ``min_aperture`` wide (not through a doorway), and not through an opening
        narrower than ``narrow_aperture`` that is ``narrowing`` times narrower than the node's own ``clearance``
        (its lateral clearance, :func:`mapping.filter.doorways.lateral_clearance`): a gap in a partial wall seen
        from a wide room, where a corridor seen along from inside it is as wide as the node's own space. With
        ``narrow_returns`` that narrow opening is bounded by beams with a return only (:meth:`_opening`). An
        opening at least ``corridor`` wide is seen through even when narrower than ``min_aperture``
        (``regions.visibility_corridor``: the caller's share of the space the two nodes stand in; beyond the
        paper, docs/semantic-graph.md "Corridors narrower than a door")."""
        reach = self._reach(xy, margin)
        if reach is None:
            return False
        if min_aperture <= 0.0 and narrow_aperture <= 0.0:
            return True
        width = self._opening(*reach, margin)
        if width < narrow_aperture:
            gap = self._opening(*reach, margin, returns_only=True) if narrow_returns else width
            if gap < narrow_aperture and clearance >= narrowing * gap:
                return False
        return width >= min_aperture or width >= corridor

    def opening(self, xy: ArrayLike, *, margin: float) -> float | None:
        """The width of the opening the point ``xy`` (this node's base frame) is seen through, as :meth:`sees`
        bounds it (inf when it reaches the edge of the field of view); None when the point is not in the free
        space of the beams."""
        reach = self._reach(xy, margin)
        return None if reach is None else self._opening(*reach, margin)

    def _reach(self, xy: ArrayLike, margin: float) -> tuple[int, float] | None:
        """The beam index and range of the point ``xy`` when it lies in the free space of the beams (index -1
        and range 0 at the laser itself), else None."""
        lx, ly, lt = self.laser_pose
        dx, dy = float(xy[0]) - lx, float(xy[1]) - ly  # type: ignore[index]
        c, s = math.cos(lt), math.sin(lt)
        x, y = c * dx + s * dy, -s * dx + c * dy
        r = math.hypot(x, y)
        if r < 1e-6:
            return -1, 0.0
        phi = math.atan2(y, x)
        b = self.bearings
        if phi < b[0] - self.step or phi > b[-1] + self.step:
            return None
        i = int(np.searchsorted(b, phi))
        lo, hi = max(i - 1, 0), min(i + 1, len(b))
        if r >= float(self.free[lo:hi].min()) - margin:
            return None
        return i, r

    def _opening(self, i: int, r: float, margin: float, *, returns_only: bool = False) -> float:
        """The opening a point at range ``r`` on beam ``i`` is seen through: the run of beams reaching past it,
        bounded by the first beams on either side that stop short of it. A point seen through a doorway from the
        other room has a narrow opening; one in the same room a wide one (or an unbounded one, inf, up to the
        field of view). With ``returns_only`` a beam with no return (free up to ``open_range`` only because
        nothing came back: out of range, a dropout, glass) bounds no opening: a point farther than
        ``open_range`` down a long hall is then bounded by the walls the beams beside it hit, not by the
        ``open_range`` ends of beams that saw nothing."""
        if i < 0:
            return math.inf  # the laser itself
        b = self.bearings
        short = self.free < r - margin
        blocked = np.flatnonzero(short & self.returned if returns_only else short)
        k = int(np.searchsorted(blocked, i))
        if len(blocked) == 0:
            return math.inf
        if k == 0 or k == len(blocked):
            if not self.full_circle:
                return math.inf  # the opening reaches the edge of the field of view
            left, right = blocked[-1], blocked[0]  # the opening spans the seam of a full circle
        else:
            left, right = blocked[k - 1], blocked[k]
        p1 = self.free[left] * np.array([math.cos(b[left]), math.sin(b[left])])
        p2 = self.free[right] * np.array([math.cos(b[right]), math.sin(b[right])])
        return float(np.hypot(*(p1 - p2)))


def covisibility(
    a: NodeView, pose_a: ArrayLike, b: NodeView, pose_b: ArrayLike, *, margin: float, min_aperture: float = 0.0,
    narrow_aperture: float = 0.0, clearance_a: float = 0.0, clearance_b: float = 0.0, narrowing: float = math.inf,
    narrow_returns: bool = False, corridor: float = math.inf,
) -> float:
    """S_ab = 1 when either node sees the other's position (module docstring, :meth:`NodeView.sees`; each node
    with its own lateral clearance), else 0. ``corridor``: an opening at least this wide is seen through even when
    narrower than ``min_aperture`` (``regions.visibility_corridor``, :meth:`NodeView.sees`)."""
    if a.sees(relative_xy(pose_a, pose_b), margin=margin, min_aperture=min_aperture, narrow_aperture=narrow_aperture,
              clearance=clearance_a, narrowing=narrowing, narrow_returns=narrow_returns, corridor=corridor):
        return 1.0
    return 1.0 if b.sees(relative_xy(pose_b, pose_a), margin=margin, min_aperture=min_aperture,
                         narrow_aperture=narrow_aperture, clearance=clearance_b, narrowing=narrowing,
                         narrow_returns=narrow_returns, corridor=corridor) else 0.0
