"""Co-visibility similarity of region bisection: who sees whom in two rooms joined by a door."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapping.events import ScanEvent
from mapping.filter.covisibility import NodeView, covisibility
from mapping.simulation.raycast import cast_rays

RES = 0.05


@pytest.fixture(scope="module")
def rooms() -> np.ndarray:
    """Room A x in [0, 5], room B x in [5.1, 10], y in [0, 4]; the shared wall at x = 5 has a door at y in [2, 3]."""
    occ = np.zeros((int(4.2 / RES), int(10.2 / RES)), dtype=bool)
    h = occ.shape[0]

    def wall(x0: float, y0: float, x1: float, y1: float) -> None:
        r0, r1 = sorted((h - int(y1 / RES) - 1, h - int(y0 / RES) - 1))
        occ[r0 : r1 + 1, int(x0 / RES) : int(x1 / RES) + 1] = True

    wall(0.0, 0.0, 10.1, 0.0)
    wall(0.0, 4.0, 10.1, 4.0)
    wall(0.0, 0.0, 0.0, 4.0)
    wall(10.1, 0.0, 10.1, 4.0)
    wall(5.0, 0.0, 5.0, 2.0)
    wall(5.0, 3.0, 5.0, 4.0)
    return occ


def view(occ: np.ndarray, pose: tuple[float, float, float], *, laser_x: float = 0.0, drop: slice | None = None) -> NodeView:
    x, y, th = pose
    origin = (x + laser_x * math.cos(th), y + laser_x * math.sin(th))
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    r = cast_rays(occ, RES, origin, th + angles, max_range=30.0)
    r = np.where(np.isfinite(r), r, np.inf)
    if drop is not None:
        r[drop] = np.inf
    scan = ScanEvent(t=0.0, angle_min=-math.pi / 2, angle_increment=math.pi / 180, range_min=0.05, range_max=30.0,
                     ranges=r, laser_pose=(laser_x, 0.0, 0.0))
    return NodeView(scan, open_range=8.0)


def test_a_node_sees_its_room_not_the_room_behind_the_wall(rooms):
    a = view(rooms, (1.0, 1.0, 0.0))
    assert a.sees((3.0, 0.5), margin=0.3)  # (4, 1.5) in room A, in a's frame
    assert not a.sees((6.0, 0.0), margin=0.3)  # (7, 1) in room B, behind the wall
    assert not a.sees((-0.5, 0.0), margin=0.3)  # behind the robot: outside the 180° field of view
    assert not a.sees((3.0, -2.0), margin=0.3)  # beyond the wall at y = 0 (x = 4, y = -1)


def test_either_node_seeing_the_other_is_enough(rooms):
    pa, pb = (1.0, 1.0, 0.0), (4.0, 1.5, 0.0)  # b faces away from a
    a, b = view(rooms, pa), view(rooms, pb)
    assert a.sees((3.0, 0.5), margin=0.3) and not b.sees((-3.0, -0.5), margin=0.3)
    assert covisibility(a, np.array(pa), b, np.array(pb), margin=0.3) == 1.0
    assert covisibility(b, np.array(pb), a, np.array(pa), margin=0.3) == 1.0


def test_rooms_see_each_other_only_through_the_door(rooms):
    at_door = view(rooms, (4.0, 2.5, 0.0))
    assert at_door.sees((3.0, 0.0), margin=0.3)  # (7, 2.5): straight through the door
    beside = (4.0, 1.0, 0.0)
    other = (7.0, 1.0, math.pi)
    assert covisibility(view(rooms, beside), np.array(beside), view(rooms, other), np.array(other), margin=0.3) == 0.0


def test_a_beam_without_return_sees_only_the_open_range(rooms):
    a = view(rooms, (1.0, 1.0, 0.0), drop=slice(85, 96))  # beams around straight ahead return nothing
    assert a.sees((3.0, 0.0), margin=0.3)
    assert not a.sees((8.5, 0.0), margin=0.3)  # farther than open_range = 8 m: not claimed as seen


def test_laser_offset_is_applied(rooms):
    # Laser 0.5 m ahead of the base, base 0.8 m from the wall x = 5, facing it: the wall is 0.3 m from the laser.
    v = view(rooms, (4.2, 1.0, 0.0), laser_x=0.5)
    assert v.sees((0.7, 0.0), margin=0.0)  # 0.2 m ahead of the laser: in free space (0.7 m from the base)
    assert not v.sees((0.9, 0.0), margin=0.0)  # just beyond the wall


def full_circle_view(occ: np.ndarray, pose: tuple[float, float, float]) -> NodeView:
    """A 360-beam scan from -180° (its seam behind the robot)."""
    x, y, th = pose
    angles = -math.pi + (2 * math.pi / 360) * np.arange(360)
    r = cast_rays(occ, RES, (x, y), th + angles, max_range=30.0)
    r = np.where(np.isfinite(r), r, np.inf)
    scan = ScanEvent(t=0.0, angle_min=-math.pi, angle_increment=2 * math.pi / 360, range_min=0.05, range_max=30.0,
                     ranges=r)
    return NodeView(scan, open_range=8.0)


def test_a_full_circle_scan_sees_a_door_behind_it_as_a_door(rooms):
    """With the door straight behind the robot the opening spans the scan's seam (±180°): it is the door's
    1 m gap, not an unbounded opening at the edge of a field of view (a 360° laser has none)."""
    a = full_circle_view(rooms, (4.0, 2.5, math.pi))  # in room A, 1 m from the door, facing away from it
    beyond = (-2.0, 0.0)  # (6, 2.5) in room B, straight through the door, in a's frame
    assert a.sees(beyond, margin=0.3)  # seen through the doorway
    assert not a.sees(beyond, margin=0.3, min_aperture=1.5)  # but through a 1 m opening, not a wide one
    assert a.sees((2.0, 0.5), margin=0.3, min_aperture=1.5)  # a point of its own room through a wide opening
