"""The cost options of the laser odometry (``nodes.scan_odometry_points`` / ``_voxel_m`` / ``_tolerance``) and its
motion filter on scalars: the filter skips exactly the scans the array arithmetic of ``between`` skips, a voxel
cloud keeps one mean per occupied cell, and the cheaper matches still recover the heading the wheels lose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapping.config import NodeConfig, SemmapConfig
from mapping.filter.laser_odometry import ScanOdometry, voxel_means
from mapping.geometry import between, wrap_angle
from tests.mapping_core.test_laser_odometry import _chain, _worst


def test_the_motion_filter_skips_exactly_the_scans_between_says_are_small() -> None:
    rng = np.random.default_rng(3)
    nc = NodeConfig(scan_odometry=True)
    lo = ScanOdometry(SemmapConfig(nodes=nc))
    empty = np.zeros((0, 2))
    last = np.array([1.0, -2.0, math.pi - 0.01])  # headings about ±π: the wrap is where scalars could differ
    assert lo.push(empty, last) is not None
    skipped = 0
    for _ in range(3000):
        step = rng.normal(0.0, [0.12, 0.12, 0.05])  # about half the steps under 0.2 m and 5°
        odom = last + step
        odom[2] = rng.choice([odom[2], odom[2] + 2 * math.pi, odom[2] - 2 * math.pi])  # unwrapped headings too
        inc = between(last, odom)
        small = math.hypot(inc[0], inc[1]) < nc.scan_odometry_step_m and abs(float(wrap_angle(inc[2]))) < math.radians(
            nc.scan_odometry_step_deg)
        pose = lo.push(empty, odom)
        assert (pose is None) == small
        skipped += small
        if pose is not None:
            last = odom
    assert 500 < skipped < 2500


def test_a_voxel_cloud_keeps_the_mean_of_each_occupied_cell() -> None:
    rng = np.random.default_rng(5)
    pts = rng.uniform(-2.0, 3.0, size=(400, 2))
    size = 0.5
    out = voxel_means(pts, size)
    cells: dict[tuple[int, int], list[np.ndarray]] = {}
    for p in pts:
        cells.setdefault((int(math.floor(p[0] / size)), int(math.floor(p[1] / size))), []).append(p)
    want = sorted(map(tuple, (np.mean(v, axis=0) for v in cells.values())))
    got = sorted(map(tuple, out))
    assert len(got) == len(cells) < len(pts)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    spread = voxel_means(pts[:: 40] * 10.0, size)  # points already in cells of their own come back as they were
    np.testing.assert_allclose(sorted(map(tuple, spread)), sorted(map(tuple, pts[:: 40] * 10.0)), atol=1e-12)
    assert voxel_means(np.zeros((0, 2)), size).shape == (0, 2)


@pytest.mark.parametrize("cheaper", [
    {"scan_odometry_voxel_m": 0.1},
    {"scan_odometry_tolerance": 1e-3},
    {"scan_odometry_voxel_m": 0.1, "scan_odometry_tolerance": 1e-3},
    {"scan_odometry_points": 60},
])
def test_the_cheaper_matches_still_recover_the_heading_the_wheels_lose(room, rng, cheaper):
    store, node_scans, truth = _chain(room, rng, NodeConfig(register_consecutive=False, scan_odometry=True, **cheaper))
    worst_m, worst_deg = _worst(store, node_scans, truth)
    assert worst_deg < 1.5 and worst_m < 0.05  # the wheels: > 20° and > 0.3 m (test_laser_odometry)
    lo = store.scan_odometry
    assert lo is not None and lo.registered + lo.fallbacks == 75 and lo.fallbacks <= 3  # nearly every scan matched
