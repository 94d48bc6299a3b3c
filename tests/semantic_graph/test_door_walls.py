"""The door-stay cut only at a gap in a wall (``regions.door_stay_wall``, mapping/filter/door_walls.py)."""

from __future__ import annotations

import numpy as np
from test_doorways import DOOR, corridor_with_side_room
from two_room_world import RES, drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.door_walls import walled_gap
from mapping.semantic_graph import SemanticGraphMapper


def _regions(config: SemmapConfig) -> tuple[int, bool]:
    """Along the corridor, through the side room's 0.9 m door and on 3 m into the room, through a 0.9 m gap between
    two 0.5 m cabinets 1.5 m inside it (nodes 0.6 m apart), seed 0: how many regions the room's nodes are in, and
    whether the room's nodes and the corridor's share no region (the real door cut)."""
    occ = corridor_with_side_room()
    h = occ.shape[0]
    for x0, x1 in ((6.0, 6.5), (7.4, 7.9)):  # the cabinets, y 4.0..4.2
        occ[h - int(4.2 / RES) - 1 : h - int(4.0 / RES) + 1, int(x0 / RES) : int(x1 / RES) + 2] = True
    x = 0.5 * sum(DOOR)
    events, t, truth = drive(occ, [(1.0, 1.5), (x, 1.5), (x, 6.0)])
    mapper = SemanticGraphMapper(config).run(events)
    idx = np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)
    region_of = mapper.ml_particle().topology.region_of
    room = {region_of[n] for n in np.flatnonzero(truth[idx, 1] > 2.5)}
    corridor = {region_of[n] for n in np.flatnonzero(truth[idx, 1] < 2.3)}
    return len(room), not room & corridor


def test_the_cut_at_a_gap_between_cabinets_is_not_drawn_and_the_cut_at_the_door_is() -> None:
    # Both gaps are 0.9 m, narrower than a door; the door-stay cut cuts the room in two at the cabinets. With
    # door_stay_wall the cabinets' 0.5 m are no wall and the cut is not drawn there; the door in the corridor's wall
    # still cuts the room off the corridor.
    base = SemmapConfig(particles=ParticleConfig(count=5)).with_overrides(
        {"regions.door_stay_alpha": 10.0, "nodes.spacing": 0.6})
    assert base.regions.door_stay_wall is None
    assert _regions(base) == (2, True)
    assert _regions(base.with_overrides({"regions.door_stay_wall": 1.0})) == (1, True)


def test_a_door_in_a_wall_is_walled_and_the_gap_between_two_cabinets_is_not() -> None:
    # The world's obstacle cells as the cloud: the 0.9 m door has 2 m of wall beyond each jamb, the 0.9 m gap
    # between the 0.5 m cabinets (y 4.0..4.2, the door's x) has 0.5 m of cabinet beyond each.
    occ = corridor_with_side_room()
    h = occ.shape[0]
    for x0, x1 in ((6.0, 6.5), (7.4, 7.9)):
        occ[h - int(4.2 / RES) - 1 : h - int(4.0 / RES) + 1, int(x0 / RES) : int(x1 / RES) + 2] = True
    rows, cols = np.nonzero(occ)
    cloud = np.column_stack([(cols + 0.5) * RES, (h - rows - 0.5) * RES])
    x = 0.5 * sum(DOOR)
    assert walled_gap(cloud, np.array([x, 2.0]), np.array([x, 3.0]), length=1.0)
    assert not walled_gap(cloud, np.array([x, 3.6]), np.array([x, 4.6]), length=1.0)
    assert walled_gap(cloud, np.array([x, 3.6]), np.array([x, 4.6]), length=0.4)  # a 0.4 m "wall" the cabinets hold
