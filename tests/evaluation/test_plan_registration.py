"""Registering a laser log to a floor plan: a drawn plan, scans ray-cast in it, a known transform recovered."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mapping.evaluation.plan_registration import (
    PlanTransform,
    plan_truth,
    register_to_plan,
    registration_quality,
    scan_endpoints,
)
from mapping.events import ScanEvent
from mapping.geometry import wrap_angle
from mapping.simulation.floor_plan import build_floor
from mapping.simulation.raycast import cast_rays

RES = 0.06  # the drawn plan's metres per pixel (not the 0.05 a search might assume)


def drawn_plan() -> np.ndarray:
    """A 3-room plan (True = occupied), black outside the building as the ipa plans are: a hallway along the
    bottom, two rooms above it with doorways, an L-shaped notch so no symmetry maps the plan onto itself."""
    occ = np.ones((170, 230), dtype=bool)
    occ[20:150, 20:210] = False  # building interior
    occ[95:100, 20:210] = True  # wall between hallway (below) and rooms (above)
    occ[20:95, 110:115] = True  # wall between the two rooms
    occ[95:100, 50:70] = False  # door to room A
    occ[95:100, 150:170] = False  # door to room B
    occ[20:60, 170:210] = True  # notch in room B's corner
    occ[120:150, 20:60] = True  # notch in the hallway's left end
    occ[30:40, 80:95] = True  # a pillar in room A
    return occ


def rooms_of(occ: np.ndarray) -> np.ndarray:
    idx = np.full(occ.shape, -1, dtype=np.int32)
    idx[97:, :] = 0
    idx[:97, :112] = 1
    idx[:97, 112:] = 2
    idx[occ] = -1
    return idx


def tour_poses() -> np.ndarray:
    """Plan-metre poses along the hallway and into both rooms."""
    h = 170
    def xy(r: float, c: float) -> tuple[float, float]:
        return (c + 0.5) * RES, (h - r - 0.5) * RES
    way = [xy(110, 70), xy(110, 200), xy(110, 160), xy(60, 160), xy(110, 160), xy(110, 60), xy(45, 60), xy(110, 60)]
    out = []
    for (x0, y0), (x1, y1) in zip(way, way[1:]):
        n = max(2, int(math.hypot(x1 - x0, y1 - y0) / 0.4))
        th = math.atan2(y1 - y0, x1 - x0)
        out += [(x0 + (x1 - x0) * s, y0 + (y1 - y0) * s, th) for s in np.linspace(0, 1, n, endpoint=False)]
    return np.array(out)


def scans_in_log_frame(occ: np.ndarray, truth: PlanTransform) -> list[tuple[ScanEvent, np.ndarray]]:
    """Scans cast in the plan at ``tour_poses``, their poses expressed in the log frame ``truth`` maps from."""
    plan_poses = tour_poses()
    c, s = math.cos(truth.theta), math.sin(truth.theta)
    rot = np.array([[c, -s], [s, c]])
    log_xy = (plan_poses[:, :2] - [truth.tx, truth.ty]) @ rot  # R^T (p - t)
    log_th = wrap_angle(plan_poses[:, 2] - truth.theta)
    angles = -math.pi / 2 + math.pi / 180 * np.arange(181)
    out = []
    for k, (pp, lx, lt) in enumerate(zip(plan_poses, log_xy, log_th)):
        r = cast_rays(occ, RES, pp[None, :2], pp[2] + angles, max_range=20.0)
        r = np.where(np.isfinite(r), r, 20.0)
        scan = ScanEvent(t=float(k), angle_min=-math.pi / 2, angle_increment=math.pi / 180, range_min=0.0,
                         range_max=20.0, ranges=r)
        out.append((scan, np.array([lx[0], lx[1], lt])))
    return out


def test_known_transform_recovered() -> None:
    occ = drawn_plan()
    truth = PlanTransform(theta=math.radians(127.0), tx=7.3, ty=2.1, resolution=RES)
    scans = scans_in_log_frame(occ, truth)
    pts = scan_endpoints(scans)
    reg = register_to_plan(pts, occ, resolution_range=(0.04, 0.075))
    got = reg.transform
    assert not got.mirrored
    assert got.resolution == pytest.approx(RES, rel=0.01)
    assert abs(wrap_angle(got.theta - truth.theta)) < math.radians(0.5)
    # Every endpoint lands within a fraction of a pixel of where the true transform puts it.
    err = np.hypot(*(got.points(pts) - truth.points(pts)).T)
    assert float(np.max(err)) < 2 * RES
    assert reg.quality.inlier_fraction > 0.95 and reg.quality.median_m < RES
    # Room truth at the recovered transform: every scan in the room it was cast in.
    floor = build_floor("drawn", occ, rooms_of(occ), ["hallway", "office", "office"], resolution=got.resolution)
    records = plan_truth(scans, floor, got)
    plan_poses = tour_poses()
    expect = floor.region_at(plan_poses[:, :2] * got.resolution / RES)
    rows, _ = floor.world_to_pixel(plan_poses[:, :2] * got.resolution / RES)
    clear = np.abs(rows - 97) > 4  # away from the hallway wall, where a pixel of error may change the room
    assert clear.sum() > 0.8 * len(records)
    assert [r.region for r, c in zip(records, clear) if c] == [f"R{k + 1}" for k, c in zip(expect, clear) if c]


def test_mirrored_plan_recovered() -> None:
    """A plan image drawn mirrored (flipped top to bottom) is registered with the mirror flag set."""
    occ = drawn_plan()
    truth = PlanTransform(theta=math.radians(-40.0), tx=3.0, ty=9.0, resolution=RES)
    pts = scan_endpoints(scans_in_log_frame(occ, truth))
    flipped = occ[::-1]
    reg = register_to_plan(pts, flipped, resolution_range=(0.05, 0.07))
    assert reg.transform.mirrored
    assert reg.quality.inlier_fraction > 0.95
    # The mirrored fit is the true one followed by the image flip (v -> H - v).
    h = occ.shape[0] * RES
    want = truth.points(pts) * [1.0, -1.0] + [0.0, h]
    assert float(np.max(np.hypot(*(reg.transform.points(pts) - want).T))) < 2 * RES


def test_quality_of_a_wrong_transform_is_poor() -> None:
    occ = drawn_plan()
    truth = PlanTransform(theta=0.3, tx=5.0, ty=4.0, resolution=RES)
    pts = scan_endpoints(scans_in_log_frame(occ, truth))
    good = registration_quality(pts, occ, truth)
    bad = registration_quality(pts, occ, PlanTransform(theta=0.33, tx=5.5, ty=4.5, resolution=RES))
    assert good.inlier_fraction > 0.95 and good.median_m < RES
    assert bad.inlier_fraction < 0.3 and bad.median_m > 0.2


def test_plan_truth_needs_the_fitted_resolution() -> None:
    occ = drawn_plan()
    floor = build_floor("drawn", occ, rooms_of(occ), ["hallway", "office", "office"], resolution=0.05)
    with pytest.raises(ValueError, match="0.05 m/px"):
        plan_truth([], floor, PlanTransform(0.0, 0.0, 0.0, RES))


@pytest.mark.realdata
def test_radish_logs_register_to_their_plans(shared_data: Path) -> None:
    """The real Freiburg 101 pair: the fitted scale is the issue's 0.0497 m/px and the endpoints lie on the walls."""
    from benchmarks.mapping.radish_common import BUILDINGS, log_path, plan_path

    if not all(log_path(n).is_file() and plan_path(p).is_file() for n, p in BUILDINGS.items()):
        pytest.skip(f"Radish logs or ipa plans not in {shared_data}")
    from benchmarks.mapping.radish_common import load_log, plan_occupied

    log = load_log("freiburg-101")
    # A narrower search than the benchmark's (0.035-0.07 m/px, both mirrors) keeps the test short.
    reg = register_to_plan(scan_endpoints(log.scans), plan_occupied(log.plan), resolution_range=(0.044, 0.056),
                           allow_mirror=False, max_points=8000)
    assert reg.transform.resolution == pytest.approx(0.0497, rel=0.01)
    assert reg.quality.median_m < 0.6 and reg.quality.inlier_fraction > 0.25
