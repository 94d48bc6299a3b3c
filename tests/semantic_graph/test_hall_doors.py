"""A door wider than ``doorways.width`` off a wide corridor, read off the hall the current region runs along
(``doorways.hall_ratio``, mapping/filter/corridor_doors.py hall_doors)."""

from __future__ import annotations

from collections import Counter

import numpy as np
from two_room_world import drive, walled

from mapping.config import ParticleConfig, SemmapConfig
from mapping.semantic_graph import SemanticGraphMapper

DOOR = (6.3, 7.7)  # the side room's 1.4 m door in the corridor's upper wall (y = 3.6)


def wide_corridor_with_side_room() -> np.ndarray:
    """A 16 m x 3.2 m corridor (y 0.4..3.6) with a 5 m x 4 m room above it, entered through a 1.4 m door."""
    return walled(17.0, 9.0, [
        (0.4, 0.4, 16.6, 0.4), (0.4, 0.4, 0.4, 3.6), (16.6, 0.4, 16.6, 3.6), (0.4, 3.6, DOOR[0], 3.6),
        (DOOR[1], 3.6, 16.6, 3.6), (4.5, 3.6, 4.5, 7.6), (9.5, 3.6, 9.5, 7.6), (4.5, 7.6, 9.5, 7.6),
        (5.0, 6.7, 6.0, 6.8), (8.6, 4.5, 8.7, 5.5),  # clutter, so no two scans are alike
    ])


def _room_has_own_region(config: SemmapConfig) -> bool:
    """Along the corridor, 1.5 m into the side room and back out by its door, on along the corridor (seed 0):
    whether the room has a region of its own (one region holds at least half the room's nodes, and they are at
    least half of it)."""
    x = 0.5 * sum(DOOR)
    events, t, truth = drive(wide_corridor_with_side_room(), [(1.0, 2.0), (x, 2.0), (x, 5.1), (x, 2.0), (16.0, 2.0)])
    mapper = SemanticGraphMapper(config).run(events)
    idx = np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)
    room = {int(i) for i in np.flatnonzero(truth[idx, 1] > 3.6)}
    region_of = list(mapper.ml_particle().topology.region_of)
    for g, k in Counter(region_of[n] for n in room).most_common():
        if k >= 0.5 * len(room) and k >= 0.5 * region_of.count(g):
            return True
    return False


def test_a_door_wider_than_the_doorway_width_off_a_wide_corridor_is_a_doorway() -> None:
    # regions.alpha 1e9 rules out eq. 6's spectral cuts and merges are ruled out, so only the door-stay cut (alpha
    # 1e-9: every draw accepts) can give the room a region. The 1.4 m door's clearance reads 1.31-1.32 m, over
    # doorways.width (1.3 m): no node is past a doorway and the room stays in the corridor's region. With hall_ratio
    # 0.5 the corridor region runs along a hall of 3.06 m clearance, so the doorway width is 1.53 m going in (the
    # current region's hall) and coming out (the hall of the region the room's region was entered from): the two
    # door-stay cuts give the room its region.
    base = SemmapConfig(particles=ParticleConfig(count=3)).with_overrides({
        "regions.alpha": 1e9, "regions.door_stay_alpha": 1e-9, "merge.overlap": 1.0,
        "merge.adjacent_overlap": None, "merge.uniform_hall": None})
    assert base.doorways.hall_ratio is None
    assert not _room_has_own_region(base)
    assert _room_has_own_region(base.with_overrides({"doorways.hall_ratio": 0.5}))
