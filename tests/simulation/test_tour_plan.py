"""The planned tour is collision-free with clearance, visits and revisits rooms, and is driven at speed."""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from sim_helpers import cell_of
from mapping.config import SimulationConfig
from mapping.simulation import generated_floor
from mapping.simulation.simulator import Tour
from mapping.simulation.tour_plan import plan_tour
from mapping.simulation.trajectory import drive


def wall_distance(floor, xy: np.ndarray) -> np.ndarray:
    """Distance from points to the nearest edge of an occupied pixel (boundary pixels via a KD-tree)."""
    occ = floor.occupied
    edge = occ & ndimage.binary_dilation(~occ)
    r, c = np.nonzero(edge)
    h = occ.shape[0]
    centres = np.column_stack([(c + 0.5) * floor.resolution, (h - r - 0.5) * floor.resolution])
    d, _ = cKDTree(centres).query(xy)
    # The nearest pixel edge is at most half a diagonal closer than its centre.
    return d - floor.resolution / np.sqrt(2.0)


def test_true_path_keeps_clearance(small_tour: Tour, small_config: SimulationConfig) -> None:
    poses = small_tour.trajectory.at(np.arange(0.0, small_tour.duration, 0.1))
    r, c = cell_of(small_tour.floor, poses[:, :2])
    assert not small_tour.floor.occupied[r, c].any()
    # Pixel-level clearance is what the planner guarantees; allow one pixel of slack for the edge geometry.
    assert wall_distance(small_tour.floor, poses[:, :2]).min() >= small_config.min_clearance - 0.05


def test_visits_rooms_and_revisits() -> None:
    floor = generated_floor(seed=2)
    cfg = SimulationConfig(tour_rooms=6, revisit_fraction=0.5)
    plan = plan_tour(floor, config=cfg, rng=np.random.default_rng(0))
    first = list(dict.fromkeys(plan.visits))
    assert len(first) == 6
    assert len(plan.visits) - len(first) == 3
    assert all(floor.rooms[i].category != "hallway" for i in plan.visits)
    # No immediate repeats; each leg ends at its room, inside it.
    assert all(a != b for a, b in zip(plan.visits, plan.visits[1:]))
    for room, leg in zip(plan.visits, plan.legs):
        assert floor.region_at(leg[-1:])[0] == room
    # One room of each non-hallway category (other than the start) is among the visits.
    cats = {floor.rooms[i].category for i in plan.visits}
    assert {"office", "lab", "lounge", "conference_room"} <= cats
    assert floor.rooms[plan.start_room].category == "elevator_lobby"


def test_drive_speed_and_turn_rate() -> None:
    floor = generated_floor(seed=2)
    cfg = SimulationConfig(tour_rooms=3)
    plan = plan_tour(floor, config=cfg, rng=np.random.default_rng(1))
    traj = drive(plan, config=cfg)
    dt = np.diff(traj.t)
    assert (dt > 0).all()
    v = np.hypot(*np.diff(traj.poses[:, :2], axis=0).T) / dt
    w = np.abs(np.diff(traj.poses[:, 2])) / dt
    assert v.max() <= cfg.speed + 1e-9 and w.max() <= cfg.turn_rate + 1e-9
    # Mostly at full speed, so the duration is the length over the speed plus turns and dwells.
    moving = traj.duration - len(plan.visits) * cfg.dwell_s
    assert plan.length / cfg.speed <= moving < 2.0 * plan.length / cfg.speed
    assert len(traj.stops) == len(plan.visits)
    for s in traj.stops:
        a, b = traj.at([s.t0, s.t1])
        assert np.allclose(a, b) and abs(s.t1 - s.t0 - cfg.dwell_s) < 1e-9


def test_tour_length_is_capped() -> None:
    floor = generated_floor(seed=2)
    cfg = SimulationConfig(tour_rooms=20, max_tour_length=60.0)
    plan = plan_tour(floor, config=cfg, rng=np.random.default_rng(1))
    assert plan.length <= 60.0 + 1e-6
    assert len(plan.visits) >= 1


def test_default_tour_is_moderately_sized() -> None:
    """Default config on generated floors: a few hundred metres at most, a few minutes of driving."""
    cfg = SimulationConfig()
    for seed in range(3):
        plan = plan_tour(generated_floor(seed=seed), config=cfg, rng=np.random.default_rng(seed))
        assert 80.0 < plan.length < cfg.max_tour_length
        assert len(set(plan.visits)) == cfg.tour_rooms
