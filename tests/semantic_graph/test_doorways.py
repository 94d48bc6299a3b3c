"""Doorways as evidence for region allocation (mapping/filter/doorways.py): a briefly entered room gets its region."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from two_room_world import drive, walled

from mapping.config import MergeConfig, ParticleConfig, RegionConfig, SemmapConfig
from mapping.filter.doorways import Passages, lateral_clearance
from mapping.filter.regions import excursion_ratio
from mapping.semantic_graph import SemanticGraphMapper

DOOR = (6.5, 7.4)  # the side room's 0.9 m door in the corridor's upper wall (y = 2.5)
# The doorway evidence as fitted (benchmarks/results/room_segmentation_fit.md); off by default.
DOORWAYS = {"regions": RegionConfig(door_alpha=10.0, open_alpha=1000.0), "merge": MergeConfig(door_refusal=True)}


def corridor_with_side_room() -> np.ndarray:
    """A 16 m x 2 m corridor (y 0.4..2.5) with a 5 m x 4 m room above it, entered through a 0.9 m door."""
    return walled(17.0, 8.0, [
        (0.4, 0.4, 16.6, 0.4), (0.4, 0.4, 0.4, 2.5), (16.6, 0.4, 16.6, 2.5), (0.4, 2.5, DOOR[0], 2.5),
        (DOOR[1], 2.5, 16.6, 2.5), (4.5, 2.5, 4.5, 6.5), (9.5, 2.5, 9.5, 6.5), (4.5, 6.5, 9.5, 6.5),
        (5.0, 5.6, 6.0, 5.7), (8.6, 3.4, 8.7, 4.4), (3.0, 0.4, 3.1, 0.7), (12.0, 2.2, 12.8, 2.5),  # clutter
    ])


def _own_region(region_of: list[int], room: set[int]) -> bool:
    """One region holds at least half the room's nodes, and the room is at least half of that region."""
    for g, k in Counter(region_of[n] for n in room).most_common():
        if k >= 0.5 * len(room) and k >= 0.5 * sum(1 for r in region_of if r == g):
            return True
    return False


@pytest.mark.parametrize("depth", [3.5, 4.0])  # 1.0 m and 1.5 m into the room: 2 and 3 nodes
def test_a_briefly_entered_room_gets_its_own_region(depth: float) -> None:
    # Along the corridor, a step into the side room and straight back out, on along the corridor. Without doorway
    # evidence (the defaults, the paper's single alpha) eq. 6 rejects the room's cut (a small side keeps a high Nc):
    # the room had its own region in 0 of 3 seeds at 1.0 m and 1 of 3 at 1.5 m.
    occ = corridor_with_side_room()
    x = 0.5 * sum(DOOR)
    events, t, truth = drive(occ, [(1.0, 1.5), (x, 1.5), (x, depth), (x, 1.5), (16.0, 1.5)])
    for seed in (0, 1, 2):
        mapper = SemanticGraphMapper(SemmapConfig(particles=ParticleConfig(count=5, seed=seed), **DOORWAYS))
        mapper = mapper.run(events)
        idx = np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)
        room = {int(i) for i in np.flatnonzero(truth[idx, 1] > 2.5)}
        assert len(room) >= 2
        region_of = list(mapper.ml_particle().topology.region_of)
        assert _own_region(region_of, room), f"seed {seed}: room nodes {sorted(room)}, regions {region_of}"


def test_lateral_clearance_is_the_free_width_across_the_heading() -> None:
    # Points 0.45 m left and right at the laser (a door), farther points outside the slab ignored.
    pts = np.array([[0.0, 0.45], [0.1, -0.45], [2.0, 0.2], [-1.0, -0.1]])
    assert lateral_clearance(pts, 0.0, slab=0.25) == pytest.approx(0.9)
    assert lateral_clearance(pts[:1], 0.0, slab=0.25) == float("inf")  # one side open


def test_cut_kind_follows_the_doorways_of_the_path() -> None:
    # Nodes 0-3 corridor, 4-5 a room (door on the stretches 3→4 and 5→6), 6-8 corridor again.
    p = Passages(slab=0.25)
    door, corridor = np.array([[0.0, 0.45], [0.0, -0.45]]), np.array([[0.0, 1.0], [0.0, -1.0]])
    for n in range(9):
        p.add_scan(n, corridor, 0.0)  # each node's own scan
        p.add_scan(n, door if n in (3, 5) else corridor, 0.0)  # the scans after it
    members = list(range(9))
    assert p.cut_kind(members, [4, 5], door_width=1.3) == "door"  # the room: both its crossings are the door
    assert p.cut_kind(members, [0, 1], door_width=1.3) == "open"  # the corridor cut in two, far from the door
    # The corridor cut at the door with the room on one side keeps the room's other door passage inside: no evidence.
    assert p.cut_kind(members, [0, 1, 2, 3], door_width=1.3) is None
    assert p.crossing(members, [4, 5]) == pytest.approx(0.9)
    assert p.crossing(list(range(4)), [0, 1]) == pytest.approx(2.0)


def _room_has_own_region(config: SemmapConfig, depth: float) -> list[bool]:
    occ = corridor_with_side_room()
    x = 0.5 * sum(DOOR)
    events, t, truth = drive(occ, [(1.0, 1.5), (x, 1.5), (x, depth), (x, 1.5), (16.0, 1.5)])
    out = []
    for seed in (0, 1, 2):
        mapper = SemanticGraphMapper(config.with_overrides({"particles.seed": seed})).run(events)
        idx = np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)
        room = {int(i) for i in np.flatnonzero(truth[idx, 1] > 2.5)}
        assert len(room) == 2
        out.append(_own_region(list(mapper.ml_particle().topology.region_of), room))
    return out


def test_a_room_entered_for_one_metre_gets_its_own_region_as_an_excursion() -> None:
    # A step 1 m into the side room (2 nodes) and back out by the same door. With the default acceptance the
    # room's region never survives (the spectral cut's Nc stays ~0.5-1.3); the excursion cut splits it off in
    # every seed.
    base = SemmapConfig(particles=ParticleConfig(count=5))
    assert not any(_room_has_own_region(base, 3.5))
    assert all(_room_has_own_region(base.with_overrides({"regions.excursion_alpha": 1.0}), 3.5))


def _passages(doors: set[int], n: int = 12) -> Passages:
    p = Passages(slab=0.25)
    door, corridor = np.array([[0.0, 0.45], [0.0, -0.45]]), np.array([[0.0, 1.0], [0.0, -1.0]])
    for k in range(n):
        p.add_scan(k, corridor, 0.0)
        p.add_scan(k, door if k in doors else corridor, 0.0)
    return p


def test_excursions_are_runs_between_two_passes_of_one_door() -> None:
    # Corridor 0-3, into a room through the door on stretch 3→4, room 4-5, out through it on 5→6, corridor 6-11.
    xy = np.array([[0, 0], [1, 0], [2, 0], [3, 0], [3, 1], [3, 2], [3, 0.2], [4, 0], [5, 0], [6, 0], [7, 0], [8, 0]],
                  dtype=float)
    kw = {"door_width": 1.3, "door_distance": 1.5, "min_nodes": 2, "max_nodes": 8}
    p = _passages({3, 5})
    assert p.excursions(range(12), xy, **kw) == [[4, 5]]
    assert p.excursions(range(6), xy, **kw) == []  # not yet come back out: no node after the exit in the region
    assert p.excursions(range(12), xy, **{**kw, "max_nodes": 1}) == []
    # Out by another door 4 m away (a room passed through): not an excursion.
    far = xy.copy()
    far[6:] += [4.0, 0.0]
    assert p.excursions(range(12), far, **kw) == []
    # Out the far side of the room in the direction it was entered (through it, not back out), even within reach.
    through = xy.copy()
    through[6:] += [0.0, 2.8]
    assert p.excursions(range(12), through, **{**kw, "door_distance": 5.0}) == []
    assert p.excursions(range(12), xy, **{**kw, "door_distance": 5.0}) == [[4, 5]]
    # A narrow spot inside splits the run: two runs of one node, below min_nodes.
    assert _passages({3, 4, 5}).excursions(range(12), xy, **kw) == []


def test_excursion_ratio_is_per_node_pair() -> None:
    # Two room nodes that see each other (1.0); of six corridor nodes two see into the room (0.5 each).
    w = np.zeros((8, 8))
    w[0, 1] = w[1, 0] = 1.0
    w[:2, 2:4] = w[2:4, :2] = 0.5
    w[2:, 2:] = 1.0
    inside = np.arange(8) < 2
    assert excursion_ratio(w, inside) == pytest.approx(0.5)
    # The same room beside a corridor three times as long: the same ratio (the Ncut would fall).
    big = np.zeros((20, 20))
    big[:8, :8] = w
    big[8:, 8:] = 1.0
    big[2:8, 8:] = big[8:, 2:8] = 1.0
    assert excursion_ratio(big, np.arange(20) < 2) == pytest.approx(0.5)
    w2 = w.copy()
    w2[:2, 2:] = w2[2:, :2] = 0.0
    assert excursion_ratio(w2, inside) == 0.0  # nothing outside sees it
    with pytest.raises(ValueError, match="inside"):
        excursion_ratio(w, np.arange(8) < 1)


def test_a_room_entered_for_two_nodes_gets_its_own_region_with_the_door_stay_cut() -> None:
    # The same 1 m step into the side room (2 nodes) and back out. With the defaults the room's region never
    # survives; the door-stay cut (regions.door_stay_alpha) splits at the door going in and coming out.
    base = SemmapConfig(particles=ParticleConfig(count=5))
    assert base.regions.door_stay_alpha is None
    assert not any(_room_has_own_region(base, 3.5))
    assert all(_room_has_own_region(base.with_overrides({"regions.door_stay_alpha": 10.0}), 3.5))


def _stay_regions(config: SemmapConfig) -> list[tuple[int, bool]]:
    """The tour ends 1 m into the side room: per seed, the room's nodes and whether they are the current region
    alone (the region a place label said there lands on)."""
    occ = corridor_with_side_room()
    x = 0.5 * sum(DOOR)
    events, t, truth = drive(occ, [(1.0, 1.5), (x, 1.5), (x, 3.5)])
    out = []
    for seed in (0, 1, 2):
        mapper = SemanticGraphMapper(config.with_overrides({"particles.seed": seed})).run(events)
        idx = np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)
        room = {int(i) for i in np.flatnonzero(truth[idx, 1] > 2.5)}
        topo = mapper.ml_particle().topology
        out.append((len(room), set(topo.members[topo.region_of[max(room)]]) <= room))
    return out


def test_a_short_stay_past_a_door_is_the_current_region_with_the_door_stay_cut() -> None:
    base = SemmapConfig(particles=ParticleConfig(count=5))
    before = _stay_regions(base)
    after = _stay_regions(base.with_overrides({"regions.door_stay_alpha": 10.0}))
    assert all(n >= 1 for n, _ in before) and not any(own for _, own in before)
    assert all(own for _, own in after), after


def _corridor_regions(config: SemmapConfig) -> list[tuple[bool, int]]:
    """The 1 m step into the side room and back out, on along the corridor: per seed, whether the room has its own
    region and how many regions the corridor's nodes are in."""
    occ = corridor_with_side_room()
    x = 0.5 * sum(DOOR)
    events, t, truth = drive(occ, [(1.0, 1.5), (x, 1.5), (x, 3.5), (x, 1.5), (16.0, 1.5)])
    out = []
    for seed in (0, 1, 2):
        mapper = SemanticGraphMapper(config.with_overrides({"particles.seed": seed})).run(events)
        idx = np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)
        room = {int(i) for i in np.flatnonzero(truth[idx, 1] > 2.5)}
        region_of = list(mapper.ml_particle().topology.region_of)
        corridor = {region_of[n] for n in range(len(region_of)) if n not in room}
        out.append((_own_region(region_of, room), len(corridor)))
    return out


def test_the_corridor_stays_one_region_across_a_room_visit_with_the_door_stay_rejoin() -> None:
    # The door-stay cut gives the room its region coming out, but the node past the door starts a region of its
    # own: the corridor is cut in two at the room, and only a §IV-A.3 merge (a scan-matched edge) joins it again,
    # which on the varied test bed's long halls seldom happens. Here merges are ruled out (no region's points can
    # all be explained) to see the cut alone: the corridor stays in two regions at every seed. With
    # regions.door_stay_rejoin the robot, back out by the door it went in by, rejoins the corridor's region; the
    # room keeps its own.
    stay = SemmapConfig(particles=ParticleConfig(count=5)).with_overrides(
        {"regions.door_stay_alpha": 10.0, "merge.overlap": 1.0, "merge.adjacent_overlap": None})
    assert stay.regions.door_stay_rejoin is None
    before = _corridor_regions(stay)
    after = _corridor_regions(stay.with_overrides({"regions.door_stay_rejoin": 0.5}))
    assert all(own and k == 2 for own, k in before), before
    assert all(own and k == 1 for own, k in after), after
