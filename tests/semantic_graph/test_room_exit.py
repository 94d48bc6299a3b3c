"""The door-stay cut on the way out of a room whose way in it refused (``regions.door_stay_exit_room``,
mapping/filter/room_exit.py)."""

from __future__ import annotations

import numpy as np
from test_doorways import DOOR, corridor_with_side_room
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.semantic_graph import SemanticGraphMapper


def _room_and_corridor(config: SemmapConfig) -> tuple[bool, int]:
    """Along the corridor, 1 m into the side room and back out by its door, on along the corridor (seed 0):
    whether the room's nodes are a region of their own (one region holds them all and nothing else) and how many
    regions the corridor's nodes are in."""
    occ = corridor_with_side_room()
    x = 0.5 * sum(DOOR)
    events, t, truth = drive(occ, [(1.0, 1.5), (x, 1.5), (x, 3.5), (x, 1.5), (16.0, 1.5)])
    mapper = SemanticGraphMapper(config).run(events)
    idx = np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)
    room = {int(i) for i in np.flatnonzero(truth[idx, 1] > 2.5)}
    region_of = list(mapper.ml_particle().topology.region_of)
    own = len({region_of[n] for n in room}) == 1 and sum(r == region_of[min(room)] for r in region_of) == len(room)
    return own, len({region_of[n] for n in range(len(region_of)) if n not in room})


def test_a_room_whose_way_in_was_not_cut_gets_its_region_on_the_way_out() -> None:
    # door_stay_alpha 1e9 refuses every door-stay draw whose r is not 0 (and alpha 1e9 every spectral cut; merges are
    # ruled out): the draw at the first node inside the room, which sees the corridor behind it through the door
    # (r 0.2 with excursion_door_distance 1 m), refuses, and the one on the way out (r read off the corridor before
    # the room, which the node past the door sees: r 1) refuses too, so the room stays in the corridor's region.
    # With door_stay_exit_room the draw on the way out moves the room's two nodes only and reads r off them (none
    # stands farther than 1 m from the door: r = 0), so the room gets its region and the corridor stays one.
    base = SemmapConfig(particles=ParticleConfig(count=5)).with_overrides({
        "regions.alpha": 1e9, "regions.door_stay_alpha": 1e9, "regions.excursion_door_distance": 1.0,
        "merge.overlap": 1.0, "merge.adjacent_overlap": None})
    assert base.regions.door_stay_exit_room is False
    assert _room_and_corridor(base) == (False, 1)
    assert _room_and_corridor(base.with_overrides({"regions.door_stay_exit_room": True})) == (True, 1)
