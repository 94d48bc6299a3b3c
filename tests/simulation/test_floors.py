"""Floor models: generated floors (seeded) and the real ipa maps with rule-based categories."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage
from scipy.spatial import cKDTree

from mapping.config import SimulationConfig
from mapping.errors import InputError
from mapping.geometry import compose
from mapping.simulation import CATEGORIES, generated_floor, ipa_floor, simulate_tour
from mapping.simulation.floor_plan import assign_free_pixels
from mapping.simulation.ipa_floor import categorise_rooms


def test_doorway_pixels_go_to_nearest_room() -> None:
    rng = np.random.default_rng(0)
    occ = rng.random((40, 50)) < 0.1
    seeds = np.full(occ.shape, -1, dtype=np.int32)
    seeds[5:15, 5:15] = 0
    seeds[25:35, 30:45] = 1
    seeds[occ] = -1
    out = assign_free_pixels(occ, seeds)
    assert (out[occ] == -1).all() and (out[~occ] >= 0).all()
    seeded = np.argwhere(seeds >= 0)
    tree = cKDTree(seeded)
    free = np.argwhere(~occ & (seeds < 0))
    d, i = tree.query(free)
    nearest = seeds[tuple(seeded[i].T)]
    got = out[tuple(free.T)]
    ok = got == nearest
    # Where the answers differ it is a tie: the other room is exactly as near.
    for (r, c), g, dd in zip(free[~ok], got[~ok], d[~ok]):
        alt, _ = cKDTree(np.argwhere(seeds == g)).query([r, c])
        assert abs(alt - dd) < 1e-9
    assert ok.mean() > 0.95


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_generated_floor_structure(seed: int) -> None:
    f = generated_floor(seed=seed)
    cats = [r.category for r in f.rooms]
    assert set(cats) == set(CATEGORIES)
    assert cats.count("hallway") == 3 and cats.count("elevator_lobby") == 1
    free = ~f.occupied
    assert (f.room_index[free] >= 0).all() and (f.room_index[f.occupied] == -1).all()
    # One connected free space: every room is reachable through doorways.
    _, n = ndimage.label(free)
    assert n == 1
    assert all(r.anchor_clearance > 0.6 for r in f.rooms)
    big = [r for r in f.rooms if r.category in ("lab", "lounge", "conference_room")]
    offices = [r for r in f.rooms if r.category == "office"]
    assert np.median([r.area for r in big]) > np.median([r.area for r in offices])
    assert f.rooms[0].appearance == "hallway" and f.rooms[0].elongation > 8


def test_generated_floor_is_seeded() -> None:
    a, b, c = generated_floor(seed=9), generated_floor(seed=9), generated_floor(seed=10)
    assert np.array_equal(a.occupied, b.occupied) and np.array_equal(a.room_index, b.room_index)
    assert a.occupied.shape != c.occupied.shape or not np.array_equal(a.occupied, c.occupied)


def test_category_rule() -> None:
    # Rooms: a long corridor, a compact 20 m² room opening onto it and another room, a big hall,
    # two mid-sized rooms (compact / elongated), small offices.
    # Median of the non-hallway, non-lobby areas is 11.5 m²: large from 23 m², lab from 46 m².
    area = [60.0, 20.0, 300.0, 40.0, 40.0, 10.0, 10.0, 12.0, 11.0, 9.0]
    width = [2.0, 4.5, 17.0, 6.3, 4.0, 3.0, 3.0, 3.4, 3.3, 3.0]
    elong = [a / w**2 for a, w in zip(area, width)]
    adj = {(0, 1): 20, (1, 5): 20, (0, 2): 20, (0, 3): 20, (0, 4): 20, (0, 6): 20, (0, 7): 20, (0, 8): 3}
    assert categorise_rooms(area, width, elong, adj) == [
        "hallway", "elevator_lobby", "lab", "conference_room", "lounge", "office", "office", "office", "office",
        "office",
    ]
    # Without its second doorway the compact room is an ordinary office (the 3-pixel touch is no door).
    adj.pop((1, 5))
    assert categorise_rooms(area, width, elong, adj)[1] == "office"


def test_ipa_floor_missing_map_names_the_file(tmp_path) -> None:
    with pytest.raises(InputError, match=r"lab_ipa\.png: map image not found"):
        ipa_floor("lab_ipa", data_dir=tmp_path)


@pytest.mark.realdata
@pytest.mark.parametrize("name,rooms,free_m2", [("lab_ipa", 10, 305), ("Freiburg52_scan", 10, 356), ("office_d", 25, 882)])
def test_ipa_floor_matches_source_table(shared_data, name: str, rooms: int, free_m2: float) -> None:
    f = ipa_floor(name, data_dir=shared_data)
    # Room counts and free areas from ipa_room_segmentation/SOURCE.md (map >= 250, gt rooms > 100 px).
    assert len(f.rooms) == rooms
    area = (~f.occupied).sum() * f.resolution**2
    assert 0.97 * free_m2 <= area <= free_m2 + 1.0  # free specks outside every room are dropped
    assert (f.room_index[~f.occupied] >= 0).all()
    cats = [r.category for r in f.rooms]
    assert "hallway" in cats and "office" in cats
    assert cats.count("elevator_lobby") <= 1


@pytest.mark.realdata
def test_tour_on_real_map_scans_agree(shared_data) -> None:
    from test_raycast import march_any

    floor = ipa_floor("lab_ipa", data_dir=shared_data)
    cfg = SimulationConfig(tour_rooms=3)
    tour = simulate_tour(floor, config=cfg, rng=np.random.default_rng(2))
    assert len(tour.plan.visits) >= 3 and tour.length > 20.0
    scans = [e for e in tour.events if e.type == "scan"]
    for k in range(0, len(scans), max(1, len(scans) // 10)):
        s, tr = scans[k], tour.truth[k]
        pose = compose(tour.start_pose, np.array([tr.x, tr.y, tr.theta]))
        assert floor.region_at(pose[None, :2])[0] >= 0
        for b in range(0, 181, 15):
            if np.isfinite(s.ranges[b]):
                refs = march_any(floor.occupied, floor.resolution, pose, pose[2] + s.angles()[b], 30.0)
                assert min(abs(s.ranges[b] - ref) for ref in refs) < 0.06
