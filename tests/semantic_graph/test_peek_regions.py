"""A place the robot only peeks into gets a region of its own (regions.peek_regions)."""

from __future__ import annotations

import numpy as np
from loop_worlds import Grid
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.semantic_graph import SemanticGraphMapper

MOUTH = 6.0  # y of the hall's lower wall, where the dead-end corridor (x 9.4-10.6) opens off it


def hall_with_dead_end() -> np.ndarray:
    """A hall 6 m wide (y 6-12, x 0.5-20.5) with a 1.2 m wide dead-end corridor 5 m deep off its lower wall."""
    g = Grid(21.0, 12.5)
    g.walls((0.5, 12.0, 20.5, 12.0), (0.5, MOUTH, 9.4, MOUTH), (10.6, MOUTH, 20.5, MOUTH), (0.5, MOUTH, 0.5, 12.0),
            (20.5, MOUTH, 20.5, 12.0), (9.4, 1.0, 9.4, MOUTH), (10.6, 1.0, 10.6, MOUTH), (9.4, 1.0, 10.6, 1.0))
    return g.occ


# Along the hall, a step into the corridor's mouth, turn round, back out and on along the hall.
PATH = [(2.1, 9.0), (10.0, 9.0), (10.0, MOUTH - 0.8), (10.0, 9.0), (19.5, 9.0)]


def _peek(config: SemmapConfig) -> tuple[int, bool]:
    """The corridor's nodes, and whether they are a region of their own (no hall node shares it)."""
    events, t, truth = drive(hall_with_dead_end(), PATH)
    mapper = SemanticGraphMapper(config).run(events)
    idx = np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)
    inside = {int(n) for n in np.flatnonzero(truth[idx, 1] < MOUTH)}
    region_of = mapper.ml_particle().topology.region_of
    own = {region_of[n] for n in inside}
    return len(inside), len(own) == 1 and all(region_of[n] not in own for n in range(len(region_of)) if n not in inside)


def test_a_node_peeked_into_through_a_doorway_gets_its_own_region() -> None:
    # eq. 6 never proposes a one-node side (regions.min_nodes = 2), so by default the node in the corridor's mouth
    # stays in the hall's region; with peek_regions it is split off at the end.
    base = SemmapConfig(particles=ParticleConfig(count=3, seed=0))
    assert base.regions.peek_regions is False
    n_before, own_before = _peek(base)
    n_after, own_after = _peek(base.with_overrides({"regions.peek_regions": True}))
    assert n_before == n_after == 1
    assert not own_before and own_after


def _hall_regions(config: SemmapConfig) -> list[tuple[int, bool]]:
    """Per seed 0-2: how many regions the hall's nodes are in, and whether the corridor's node is a region alone."""
    events, t, truth = drive(hall_with_dead_end(), PATH)
    out = []
    for seed in (0, 1, 2):
        mapper = SemanticGraphMapper(config.with_overrides({"particles.seed": seed})).run(events)
        idx = np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)
        inside = {int(n) for n in np.flatnonzero(truth[idx, 1] < MOUTH)}
        topo = mapper.ml_particle().topology
        hall = {topo.region_of[n] for n in range(topo.n_nodes) if n not in inside}
        out.append((len(hall), all(set(topo.members[topo.region_of[n]]) == {n} for n in inside)))
    return out


def test_the_hall_stays_one_region_across_a_peek_with_the_door_stay_peek() -> None:
    # The door-stay cut (regions.door_stay_alpha) at the node in the corridor's mouth splits the hall behind it off;
    # its rejoin (door_stay_rejoin) reads a room of two nodes or more, so the robot, straight back out, stays with
    # the node it peeked into, or is cut off it at the next node as if past a door: the hall ends in two regions at
    # every seed (merges are ruled out, no region's points can all be explained, to see the cuts alone). With
    # regions.door_stay_peek no cut is drawn coming back out and the robot rejoins the hall's region.
    stay = SemmapConfig(particles=ParticleConfig(count=3)).with_overrides({
        "regions.door_stay_alpha": 10.0, "regions.door_stay_rejoin": 0.5, "merge.overlap": 1.0,
        "merge.adjacent_overlap": None})  # fmt: skip
    assert stay.regions.door_stay_peek is False
    before = _hall_regions(stay)
    after = _hall_regions(stay.with_overrides({"regions.door_stay_peek": True}))
    assert all(k == 2 for k, _ in before), before
    assert all(k == 1 for k, _ in after), after
    assert sum(own for _, own in after) >= 2, after  # the node peeked into keeps its region where the cut was drawn
