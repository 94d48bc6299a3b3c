"""``regions.visibility_narrowing``: a gap in a partial wall seen from a wide room is no co-visibility, a corridor
seen along from inside it still is (docs/semantic-graph.md, "Narrow openings seen from a wide room")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapping.config import SemmapConfig
from mapping.events import ScanEvent
from mapping.filter.covisibility import NodeView, covisibility
from mapping.filter.doorways import lateral_clearance
from mapping.simulation.raycast import cast_rays

RES = 0.05


def grid(walls: list[tuple[float, float, float, float]], width: float, height: float) -> np.ndarray:
    occ = np.zeros((int(height / RES) + 2, int(width / RES) + 2), dtype=bool)
    h = occ.shape[0]
    for x0, y0, x1, y1 in walls:
        r0, r1 = sorted((h - int(y1 / RES) - 1, h - int(y0 / RES) - 1))
        occ[r0 : r1 + 1, int(x0 / RES) : int(x1 / RES) + 1] = True
    return occ


@pytest.fixture(scope="module")
def open_plan() -> np.ndarray:
    """Lounge x in [0, 6], y in [0, 6]; the partial wall at x = 6 stops at y = 4.4: a 1.6 m gap into the next room
    (x in [6, 10]); the clearance across the lounge is 6 m."""
    return grid([(0, 0, 10, 0), (0, 6, 10, 6), (0, 0, 0, 6), (10, 0, 10, 6), (6, 0, 6, 4.4)], 10.1, 6.1)


@pytest.fixture(scope="module")
def corridor() -> np.ndarray:
    """A straight corridor 1.6 m wide (y in [0, 1.6]) and 10 m long."""
    return grid([(0, 0, 10, 0), (0, 1.6, 10, 1.6), (0, 0, 0, 1.6), (10, 0, 10, 1.6)], 10.1, 1.7)


def node(occ: np.ndarray, pose: tuple[float, float, float]) -> tuple[NodeView, float]:
    """The node's view (180° laser at the base) and its own lateral clearance."""
    x, y, th = pose
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    r = cast_rays(occ, RES, (x, y), th + angles, max_range=30.0)
    r = np.where(np.isfinite(r), r, np.inf)
    scan = ScanEvent(t=0.0, angle_min=-math.pi / 2, angle_increment=math.pi / 180, range_min=0.05, range_max=30.0,
                     ranges=r, laser_pose=(0.0, 0.0, 0.0))
    ok = np.isfinite(r)
    points = np.c_[r[ok] * np.cos(angles[ok]), r[ok] * np.sin(angles[ok])]
    return NodeView(scan, open_range=8.0), lateral_clearance(points, 0.0, slab=0.25)


def narrowing(**fields: float) -> dict[str, float | bool]:
    cfg = SemmapConfig().with_overrides({f"regions.{k}": v for k, v in fields.items()}).regions
    assert cfg.visibility_narrowing is not None
    opt = {"narrow_aperture": cfg.visibility_narrowing_aperture, "narrowing": cfg.visibility_narrowing}
    if "visibility_narrowing_returns" in fields:
        opt["narrow_returns"] = cfg.visibility_narrowing_returns
    return opt


def test_a_gap_in_a_partial_wall_seen_from_a_wide_room_is_not_covisible(open_plan):
    pa, pb = (3.0, 3.0, 0.0), (7.0, 5.4, 0.0)  # b just past the gap, facing away from the lounge
    a, clear_a = node(open_plan, pa)
    b, clear_b = node(open_plan, pb)
    assert clear_a == pytest.approx(6.0, abs=0.15)
    assert covisibility(a, np.array(pa), b, np.array(pb), margin=0.3, min_aperture=1.3) == 1.0  # 1.6 m > 1.3 m
    opt = narrowing(visibility_narrowing=2.5, visibility_narrowing_aperture=1.8)
    assert covisibility(a, np.array(pa), b, np.array(pb), margin=0.3, min_aperture=1.3, clearance_a=clear_a,
                        clearance_b=clear_b, **opt) == 0.0
    assert a.sees((2.0, 1.0), margin=0.3, min_aperture=1.3, clearance=clear_a, **opt)  # (5, 4) in the lounge


def test_a_corridor_as_narrow_as_the_gap_stays_covisible_along_it(corridor):
    pa, pb = (1.0, 0.8, 0.0), (6.0, 0.8, 0.0)
    a, clear_a = node(corridor, pa)
    b, clear_b = node(corridor, pb)
    assert clear_a == pytest.approx(1.6, abs=0.15)
    opt = narrowing(visibility_narrowing=2.5, visibility_narrowing_aperture=1.8)
    assert covisibility(a, np.array(pa), b, np.array(pb), margin=0.3, min_aperture=1.3, clearance_a=clear_a,
                        clearance_b=clear_b, **opt) == 1.0


def test_opening_is_the_width_sees_bounds(open_plan):
    a, _ = node(open_plan, (3.0, 3.0, 0.0))
    beyond = (4.0, 2.4)  # (7, 5.4): the next room, seen through the 1.6 m gap in the partial wall
    width = a.opening(beyond, margin=0.3)
    assert width is not None and 1.3 < width < 2.0
    assert a.sees(beyond, margin=0.3, min_aperture=width - 0.01)
    assert not a.sees(beyond, margin=0.3, min_aperture=width + 0.01)
    assert a.opening((2.0, 1.0), margin=0.3) == math.inf  # in the lounge: up to the edge of the field of view
    assert a.opening((0.0, 0.0), margin=0.3) == math.inf  # the laser itself
    assert a.opening((12.0, 0.0), margin=0.3) is None  # behind the far wall: not in the free space


def test_a_far_end_seen_past_beams_with_no_return_is_no_gap():
    """A node in a hall 6 m wide (side walls at y = ±3 m) looks at a point 11 m ahead: the beams within 5° of it
    return from the far wall at 14 m, the beams 6-20° either side return nothing (the real Freiburg 101 hall:
    glass, dark or too far). With every beam stopping short of the point bounding its opening, the
    no-return beams (free up to open_range, 8 m) bound a 1.5 m "gap" and the old rule cuts the hall lengthwise;
    bounded by beams with a return, the opening is the hall's width and the point stays co-visible."""
    bearings = np.radians(np.arange(-90.0, 91.0))
    ranges = np.where(np.abs(bearings) <= np.radians(5.5), 14.0, 3.0 / np.maximum(np.abs(np.sin(bearings)), 1e-9))
    ranges = np.where((np.abs(bearings) > np.radians(5.5)) & (np.abs(bearings) <= np.radians(20.5)), np.inf, ranges)
    scan = ScanEvent(t=0.0, angle_min=-math.pi / 2, angle_increment=math.pi / 180, range_min=0.05, range_max=30.0,
                     ranges=np.minimum(ranges, 100.0), laser_pose=(0.0, 0.0, 0.0))
    view = NodeView(scan, open_range=8.0)
    far = (11.0, 0.0)
    width = view.opening(far, margin=0.3)
    assert width is not None and 1.3 < width < 1.8  # bounded by the 8 m ends of the no-return beams
    opt = narrowing(visibility_narrowing=2.5, visibility_narrowing_aperture=2.0)
    assert not view.sees(far, margin=0.3, min_aperture=1.3, clearance=6.0, **opt)
    assert view.sees(far, margin=0.3, min_aperture=1.3, clearance=6.0, narrow_returns=True, **opt)


def test_a_gap_bounded_by_returns_is_still_a_gap_with_narrow_returns(open_plan):
    pa, pb = (3.0, 3.0, 0.0), (7.0, 5.4, 0.0)
    a, clear_a = node(open_plan, pa)
    b, clear_b = node(open_plan, pb)
    opt = narrowing(visibility_narrowing=2.5, visibility_narrowing_aperture=1.8, visibility_narrowing_returns=True)
    assert covisibility(a, np.array(pa), b, np.array(pb), margin=0.3, min_aperture=1.3, clearance_a=clear_a,
                        clearance_b=clear_b, **opt) == 0.0
