"""The door-stay cut at a gap with nothing behind it (``regions.door_stay_unseen``, mapping/filter/unseen_door.py)."""

from __future__ import annotations

import numpy as np
from test_doorways import DOOR, corridor_with_side_room
from two_room_world import RES, drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.semantic_graph import SemanticGraphMapper


def _room_regions(config: SemmapConfig) -> int:
    """Along the corridor, through the side room's door and on 3 m into the room, through a 0.9 m gap between two
    0.5 m cabinets 1.5 m inside it (nodes 0.6 m apart): how many regions the room's nodes are in, seed 0."""
    occ = corridor_with_side_room()
    h = occ.shape[0]
    for x0, x1 in ((6.0, 6.5), (7.4, 7.9)):  # the cabinets, y 4.0..4.2
        occ[h - int(4.2 / RES) - 1 : h - int(4.0 / RES) + 1, int(x0 / RES) : int(x1 / RES) + 2] = True
    x = 0.5 * sum(DOOR)
    events, t, truth = drive(occ, [(1.0, 1.5), (x, 1.5), (x, 6.0)])
    mapper = SemanticGraphMapper(config).run(events)
    idx = np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)
    region_of = mapper.ml_particle().topology.region_of
    return len({region_of[n] for n in np.flatnonzero(truth[idx, 1] > 2.5)})


def test_a_gap_with_no_node_behind_it_no_longer_cuts_the_room_for_certain() -> None:
    # The gap between the cabinets is narrower than a door, and the room's nodes before it all stand within
    # excursion_door_distance of it, so the door-stay cut reads r = 0 there and cuts the room in two; with
    # door_stay_unseen="spectral" no door-stay cut is drawn at the gap and the room stays one region.
    base = SemmapConfig(particles=ParticleConfig(count=5)).with_overrides(
        {"regions.door_stay_alpha": 10.0, "nodes.spacing": 0.6})
    assert base.regions.door_stay_unseen == "none"
    assert _room_regions(base) == 2
    assert _room_regions(base.with_overrides({"regions.door_stay_unseen": "spectral"})) == 1
