"""Entity extraction and centroids on hand-drawn label images (Urban paper §3.1)."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.urban.centroids import depth_from_disparity_png, depth_from_mm_png, entity_centroids, optical_to_world
from mapping.urban.classes import ClassTable
from mapping.urban.entities import extract_entities
from mapping.urban.route import Camera

SKY, BUILDING, ROAD = 0, 1, 4
TABLE = ClassTable()


def scene() -> np.ndarray:
    """40 x 60: sky, a big building left, a smaller one right, a third tiny one, road across the bottom."""
    lab = np.full((40, 60), SKY, np.uint8)
    lab[5:25, 2:20] = BUILDING  # 360 px, left half (cols < 30)
    lab[8:20, 40:52] = BUILDING  # 144 px, right
    lab[2:4, 25:27] = BUILDING  # 4 px: the third blob of the class
    lab[30:40, 10:60] = ROAD  # 500 px, mostly right of centre... 20 cols left, 30 right
    lab[30:40, 0:10] = 255  # unlabelled: never an entity
    return lab


def test_counts_sides_and_slots() -> None:
    ents = extract_entities(scene(), classes=TABLE, max_per_class=2, min_area=10)
    by = {(e.cls, e.slot): e for e in ents}
    assert sorted(by) == [(SKY, 0), (BUILDING, 0), (BUILDING, 1), (ROAD, 0)]
    assert by[(BUILDING, 0)].area == 360 and by[(BUILDING, 0)].side == "left"
    assert by[(BUILDING, 1)].area == 144 and by[(BUILDING, 1)].side == "right"
    assert by[(ROAD, 0)].side == "right"
    assert by[(BUILDING, 0)].u == pytest.approx(10.5) and by[(BUILDING, 0)].v == pytest.approx(14.5)


def test_road_is_right_even_when_mostly_left() -> None:
    lab = np.zeros((20, 40), np.uint8)
    lab[10:20, 0:30] = ROAD  # 3/4 of it left of centre
    lab[0:5, 0:8] = BUILDING
    ents = extract_entities(lab, classes=TABLE, min_area=1)
    sides = {e.cls: e.side for e in ents}
    assert sides[ROAD] == "right" and sides[BUILDING] == "left"


def test_max_per_class_and_area_threshold() -> None:
    lab = scene()
    assert len([e for e in extract_entities(lab, classes=TABLE, max_per_class=3, min_area=1) if e.cls == BUILDING]) == 3
    assert len([e for e in extract_entities(lab, classes=TABLE, max_per_class=1, min_area=1) if e.cls == BUILDING]) == 1
    # The 4-px blob is below a 10-px threshold even with room for three per class.
    assert len([e for e in extract_entities(lab, classes=TABLE, max_per_class=3, min_area=10) if e.cls == BUILDING]) == 2


def test_diagonal_touching_pixels_are_one_entity_under_moore_connectivity() -> None:
    lab = np.zeros((10, 10), np.uint8)
    lab[2, 2] = lab[3, 3] = lab[4, 4] = BUILDING
    assert len([e for e in extract_entities(lab, classes=TABLE, min_area=1, connectivity=8) if e.cls == BUILDING]) == 1
    assert len([e for e in extract_entities(lab, classes=TABLE, min_area=1, connectivity=4, max_per_class=5)
                if e.cls == BUILDING]) == 3  # fmt: skip


def test_centroids_back_project_and_ignore_holes() -> None:
    lab = scene()
    cam = Camera(fx=50.0, fy=50.0, cx=30.0, cy=20.0, baseline=0.12)
    disp_px = 50.0 * 0.12 / 10.0  # a wall 10 m away
    png = np.full(lab.shape, int(round(disp_px * 256)), np.uint16)
    png[5:10, 2:20] = 0  # a hole in the left building (invalid disparity)
    depth = depth_from_disparity_png(png, fx=cam.fx, baseline=0.12)
    assert np.isnan(depth[6, 5]) and depth[20, 5] == pytest.approx(10.0, rel=5e-3)
    ents = [e for e in extract_entities(lab, classes=TABLE, min_area=10) if e.cls == BUILDING]
    pts = entity_centroids(ents, depth=depth, camera=cam, shape=lab.shape, max_depth=80.0)
    # Hole pixels are left out: the centroid is that of the valid part of the wall.
    assert pts[0, 2] == pytest.approx(10.0, rel=5e-3)
    assert pts[0, 0] == pytest.approx((10.5 - 30.0) * 10.0 / 50.0, abs=0.15)
    assert pts[0, 1] == pytest.approx((17.0 - 20.0) * 10.0 / 50.0, abs=0.15)  # rows 10..24 remain
    assert pts[1, 2] == pytest.approx(10.0, rel=5e-3)
    world = optical_to_world(pts, pose=np.array([100.0, 5.0, 0.0, np.pi / 2]), camera_pose=np.array([0, 0, 1.5, 0]))
    # Facing north (+y): the wall 10 m ahead is at y = 5 + 10, its left offset goes to -x.
    assert world[0, 1] == pytest.approx(15.0, rel=5e-3)
    assert world[0, 0] == pytest.approx(100.0 + pts[0, 0], abs=1e-6)
    assert world[0, 2] == pytest.approx(1.5 - pts[0, 1], abs=1e-6)


def test_depth_png_in_millimetres() -> None:
    d = depth_from_mm_png(np.array([[0, 1500]], np.uint16))
    assert np.isnan(d[0, 0]) and d[0, 1] == pytest.approx(1.5)


def test_monocular_fallbacks() -> None:
    lab = scene()
    ents = [e for e in extract_entities(lab, classes=TABLE, min_area=10) if e.cls in (BUILDING, ROAD)]
    img = entity_centroids(ents, depth=None, camera=None, shape=lab.shape, monocular="image_plane",
                           image_plane_scale=60.0)  # fmt: skip
    assert img[0, 0] == pytest.approx(10.5 - 30.0) and img[0, 2] == 0.0  # 1 unit per pixel at scale = width
    cam = Camera(fx=50.0, fy=50.0, cx=30.0, cy=20.0)
    flat = entity_centroids(ents, depth=None, camera=cam, shape=lab.shape, monocular="flat_ground", camera_height=1.5)
    road = [p for e, p in zip(ents, flat) if e.cls == ROAD][0]
    assert road[2] == pytest.approx(50.0 * 1.5 / (39 - 20))  # its lowest row meets the ground


def test_monocular_auto_follows_the_route() -> None:
    from pathlib import Path

    from mapping.config import UrbanConfig
    from mapping.urban.features import has_depth, labels_to_slots, monocular_mode, resolve_monocular
    from mapping.urban.route import Frame, Route

    cam = Camera(fx=50.0, fy=50.0, cx=30.0, cy=20.0, baseline=0.12)
    z = np.zeros(4)
    mono = Frame("a", 0.0, 1, z, None, z, labels=Path("a.png"))
    stereo = Frame("b", 1.0, 2, z, cam, z, labels=Path("b.png"), disparity=Path("b_d.png"))
    no_baseline = Frame("c", 2.0, 3, z, Camera(fx=50.0, fy=50.0, cx=30.0, cy=20.0), z, labels=Path("c.png"),
                        disparity=Path("c_d.png"))  # fmt: skip
    assert [has_depth(f) for f in (mono, stereo, no_baseline)] == [False, True, False]
    auto = UrbanConfig()
    assert auto.monocular == "auto"
    assert monocular_mode(auto, Route(Path("."), [mono, no_baseline], TABLE)) == "flat_ground"
    assert monocular_mode(auto, Route(Path("."), [mono, stereo], TABLE)) == "image_plane"
    assert monocular_mode(auto) == "flat_ground"  # one frame, no route: it has no depth
    explicit = UrbanConfig(monocular="image_plane")
    assert resolve_monocular(explicit, Route(Path("."), [mono], TABLE)) is explicit
    assert resolve_monocular(auto, Route(Path("."), [mono], TABLE)).monocular == "flat_ground"
    # A frame without depth under "auto" gets exactly the flat-ground centroids.
    lab = scene()
    a = labels_to_slots(lab, None, None, classes=TABLE, cfg=UrbanConfig(pixel_stride=1))
    b = labels_to_slots(lab, None, None, classes=TABLE, cfg=UrbanConfig(pixel_stride=1, monocular="flat_ground"))
    c = labels_to_slots(lab, None, None, classes=TABLE, cfg=UrbanConfig(pixel_stride=1, monocular="image_plane"))
    assert np.array_equal(a.points, b.points) and not np.array_equal(a.points, c.points)
