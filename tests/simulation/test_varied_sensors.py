"""The test bed's sensor, motion and plan knobs (issue 19 item 1): field of view, odometry bias, pauses, furniture."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapping.config import SimulationConfig
from mapping.geometry import between
from mapping.simulation import generated_floor, ipa_floor, simulate_tour
from mapping.simulation.floor_plan import FloorPlan, build_floor
from mapping.simulation.simulator import floor_from_spec, simulate_scans
from mapping.simulation.trajectory import simulate_odometry

EXACT = dict(range_noise_std=0.0, dropout_rate=0.0)


def _box(furniture: bool) -> FloorPlan:
    """A 10 m × 4 m room (0.05 m/px, 1-pixel walls), optionally with a 1 m × 1 m table 2 m right of its centre."""
    occ = np.zeros((80, 200), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    floor = build_floor("box", occ, np.where(occ, -1, 0).astype(np.int32), ["office"])
    if not furniture:
        return floor
    table = np.zeros_like(occ)
    table[30:50, 140:160] = True  # x 7-8 m, y 1.5-2.5 m
    return FloorPlan(floor.name, floor.occupied, floor.room_index, floor.rooms, floor.resolution, floor.meta, table)


def _beam_angles(cfg: SimulationConfig) -> np.ndarray:
    tour = simulate_tour(generated_floor(seed=5), config=cfg.model_copy(update={"tour_rooms": 1}),
                         rng=np.random.default_rng(0))
    scan = next(e for e in tour.events if e.type == "scan")
    return scan.angle_min + scan.angle_increment * np.arange(len(scan.ranges))


def test_180_degree_scan_has_no_beam_behind_and_360_sees_the_wall_behind() -> None:
    angles = _beam_angles(SimulationConfig(fov_deg=180.0, beams=181))
    assert np.abs(angles).max() <= math.pi / 2 + 1e-9
    angles = _beam_angles(SimulationConfig(fov_deg=360.0, beams=361))
    assert np.isclose(angles.min(), -math.pi) and np.isclose(angles.max(), math.pi)
    # In the box, 3 m from the left wall and facing +x: the 360° scan's backward beam reads 3 m (minus the wall's
    # pixel edge), the 180° scan has no such beam.
    floor = _box(False)
    pose = np.array([[3.0 + 0.05, 2.0 + 0.013, 0.0]])
    r360 = simulate_scans(floor, pose, config=SimulationConfig(fov_deg=360.0, beams=361, **EXACT),
                          rng=np.random.default_rng(0))[0]
    assert abs(r360[0] - 3.0) < 0.01 and abs(r360[-1] - 3.0) < 0.01
    assert abs(r360[180] - (10.0 - 0.05 - 3.05)) < 0.01


def test_scale_and_turn_bias_change_the_odometry_by_exactly_the_bias() -> None:
    """No random noise: odometry's path length is (1 + scale bias) × the true one, its turn (1 + turn bias) × true."""
    quiet = dict(odom_trans_noise=0.0, odom_rot_noise=0.0, odom_drift_per_m=0.0)
    s = np.linspace(0.0, 1.0, 201)
    # An S-curve: 10 m forward while the heading swings ±0.6 rad.
    x, th = 10.0 * s, 0.6 * np.sin(2 * np.pi * s)
    y = np.concatenate([[0.0], np.cumsum(np.sin(th[:-1]) * np.diff(x))])
    true = np.column_stack([x, y, th])
    cfg = SimulationConfig(odom_scale_bias=0.05, odom_turn_bias=-0.1, **quiet)
    odom = simulate_odometry(true, config=cfg, rng=np.random.default_rng(0))
    length = lambda p: float(np.hypot(*np.diff(p[:, :2], axis=0).T).sum())  # noqa: E731
    turn = lambda p: float(np.abs(np.diff(p[:, 2])).sum())  # noqa: E731
    assert length(odom) == pytest.approx(1.05 * length(true), rel=1e-9)
    assert turn(odom) == pytest.approx(0.9 * turn(true), rel=1e-9)
    # Curvature bias: a straight 10 m reads as an arc turning 0.02 rad per metre.
    line = np.column_stack([s * 10.0, np.zeros_like(s), np.zeros_like(s)])
    arc = simulate_odometry(line, config=SimulationConfig(odom_curvature_bias=0.02, **quiet), rng=np.random.default_rng(0))
    assert arc[-1, 2] == pytest.approx(0.2, rel=1e-9)
    assert length(arc) == pytest.approx(10.0, rel=1e-9)


def test_pauses_stop_the_robot_along_the_way_and_leave_the_route_unchanged() -> None:
    base_cfg = SimulationConfig(tour_rooms=3, revisit_fraction=0.0, **EXACT)
    base = simulate_tour(generated_floor(seed=5), config=base_cfg, rng=np.random.default_rng(3))
    cfg = base_cfg.model_copy(update={"pause_per_m": 0.1, "pause_s": 4.0})
    paused = simulate_tour(generated_floor(seed=5), config=cfg, rng=np.random.default_rng(3))
    assert paused.plan.visits == base.plan.visits and paused.length == base.length
    # Stationary spans that are not the dwell at a visited room: pose repeated pause_s later.
    t, p = paused.trajectory.t, paused.trajectory.poses
    still = np.flatnonzero((np.abs(np.diff(p, axis=0)).max(axis=1) == 0.0) & np.isclose(np.diff(t), 4.0))
    dwell = {round(s.t0, 6) for s in paused.trajectory.stops}
    pauses = [i for i in still if round(float(t[i]), 6) not in dwell]
    assert len(pauses) >= 3  # Poisson(0.1/m) over tens of metres
    assert paused.duration == pytest.approx(base.duration + 4.0 * len(pauses), abs=1e-6)
    # Up to the first pause the robot sensed the same (exact ranges: noise is drawn for all scans at once).
    first = float(t[pauses[0]])
    a = [e.ranges for e in base.events if e.type == "scan" and e.t <= first]
    b = [e.ranges for e in paused.events if e.type == "scan" and e.t <= first]
    assert len(a) == len(b) and all(np.array_equal(u, v) for u, v in zip(a, b))


def test_furniture_is_in_the_scans_not_in_the_rooms() -> None:
    plain, furnished = _box(False), _box(True)
    pose = np.array([[5.0 + 0.013, 2.0 + 0.007, 0.0]])
    cfg = SimulationConfig(**EXACT)
    r0 = simulate_scans(plain, pose, config=cfg, rng=np.random.default_rng(0))[0]
    r1 = simulate_scans(furnished, pose, config=cfg, rng=np.random.default_rng(0))[0]
    assert abs(r0[90] - (9.95 - 5.013)) < 0.01  # straight ahead: the far wall
    assert abs(r1[90] - (7.0 - 5.013)) < 0.01  # the table's near edge
    assert np.array_equal(furnished.room_index, plain.room_index)
    assert furnished.region_at(np.array([[7.5, 2.0]]))[0] == 0  # a table pixel still belongs to its room


def test_ipa_furniture_plan_keeps_the_rooms_and_blocks_the_laser(shared_data) -> None:
    plain = ipa_floor("lab_ipa", data_dir=shared_data)
    furnished = floor_from_spec("ipa:lab_ipa+furniture", data_dir=shared_data)
    assert furnished.furniture is not None and furnished.furniture.sum() > 5000
    assert not (furnished.furniture & plain.occupied).any()
    assert np.array_equal(furnished.room_index, plain.room_index) and np.array_equal(furnished.occupied, plain.occupied)
    assert [r.category for r in furnished.rooms] == [r.category for r in plain.rooms]
    cfg = SimulationConfig(tour_rooms=3)
    tour = simulate_tour(furnished, config=cfg, rng=np.random.default_rng(0))
    # The robot never drives through furniture, its truth is the plain plan's rooms, and furniture shortens beams.
    xy = tour.trajectory.at(np.arange(0.0, tour.duration, 0.5))[:, :2]
    rows, cols = furnished.world_to_pixel(xy)
    assert not furnished.furniture[rows, cols].any()
    region = {r.t: r.region for r in tour.truth}
    scan_t = [e.t for e in tour.events if e.type == "scan"]
    true_rooms = plain.region_at(tour.trajectory.at(scan_t)[:, :2])
    assert [region[t] for t in scan_t] == [plain.rooms[k].id for k in true_rooms]
    poses = tour.trajectory.at(scan_t)
    exact = SimulationConfig(**EXACT)
    r_plain = simulate_scans(plain, poses, config=exact, rng=np.random.default_rng(0))
    r_furn = simulate_scans(furnished, poses, config=exact, rng=np.random.default_rng(0))
    both = np.isfinite(r_plain) & np.isfinite(r_furn)
    assert (r_furn[both] <= r_plain[both] + 1e-9).all()
    assert (r_furn[both] < r_plain[both] - 0.1).mean() > 0.05


def test_furniture_suffix_is_checked() -> None:
    with pytest.raises(ValueError, match=r"\+furniture"):
        floor_from_spec("ipa:lab_ipa+chairs")


def test_bias_relative_motion_matches_between() -> None:
    """The bias acts on the robot-frame step: a straight step forward stays straight forward, only longer."""
    true = np.array([[0.0, 0.0, 0.3], [math.cos(0.3), math.sin(0.3), 0.3]])
    cfg = SimulationConfig(odom_trans_noise=0.0, odom_rot_noise=0.0, odom_drift_per_m=0.0, odom_scale_bias=0.1)
    odom = simulate_odometry(true, config=cfg, rng=np.random.default_rng(0))
    assert np.allclose(between(odom[0], odom[1]), [1.1, 0.0, 0.0])
