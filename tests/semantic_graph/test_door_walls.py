"""The door-stay cut only at a gap in a wall (``regions.door_stay_wall``, mapping/filter/door_walls.py) or where the
doorway is the only way through (``regions.door_stay_closure``, mapping/filter/door_closure.py)."""

from __future__ import annotations

import numpy as np
from test_doorways import DOOR, corridor_with_side_room
from two_room_world import RES, drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.door_closure import separated
from mapping.filter.door_walls import walled_gap
from mapping.geometry import transform_points
from mapping.semantic_graph import SemanticGraphMapper

BASE = SemmapConfig(particles=ParticleConfig(count=5)).with_overrides(
    {"regions.door_stay_alpha": 10.0, "nodes.spacing": 0.6})


def _world() -> np.ndarray:
    """The corridor with the side room and its 0.9 m door, and two 0.5 m cabinets 0.9 m apart (y 4.0..4.2, the door's
    x), 1.5 m inside the room."""
    occ = corridor_with_side_room()
    h = occ.shape[0]
    for x0, x1 in ((6.0, 6.5), (7.4, 7.9)):
        occ[h - int(4.2 / RES) - 1 : h - int(4.0 / RES) + 1, int(x0 / RES) : int(x1 / RES) + 2] = True
    return occ


def _tour(config: SemmapConfig) -> tuple[SemanticGraphMapper, np.ndarray]:
    """Along the corridor, through the door and on 3 m into the room, through the cabinets' gap (nodes 0.6 m apart),
    seed 0: the mapper and each node's true y."""
    x = 0.5 * sum(DOOR)
    events, t, truth = drive(_world(), [(1.0, 1.5), (x, 1.5), (x, 6.0)])
    mapper = SemanticGraphMapper(config).run(events)
    idx = np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)
    return mapper, truth[idx, 1]


def _regions(config: SemmapConfig) -> tuple[int, bool]:
    """On :func:`_tour`: how many regions the room's nodes are in, and whether they share none with the corridor's."""
    mapper, y = _tour(config)
    region_of = mapper.ml_particle().topology.region_of
    room = {region_of[n] for n in np.flatnonzero(y > 2.5)}
    corridor = {region_of[n] for n in np.flatnonzero(y < 2.3)}
    return len(room), not room & corridor


def test_the_cut_at_a_gap_between_cabinets_is_not_drawn_with_either_doorway_test() -> None:
    # Both gaps are 0.9 m, narrower than a door; the door-stay cut cuts the room in two at the cabinets. With
    # door_stay_wall the cabinets' 0.5 m are no wall, with door_stay_closure the free space goes round them, and the
    # cut is not drawn there; the room stays apart from the corridor.
    assert BASE.regions.door_stay_wall is None and BASE.regions.door_stay_closure is None
    assert _regions(BASE) == (2, True)
    assert _regions(BASE.with_overrides({"regions.door_stay_wall": 1.0})) == (1, True)
    assert _regions(BASE.with_overrides({"regions.door_stay_closure": 2.0})) == (1, True)


def test_closing_the_door_separates_the_corridor_from_the_room_and_closing_the_cabinets_gap_does_not() -> None:
    # The mapper's own node scans at the ML particle's estimates: the node before the door and the first past it are
    # in two free-space components once the door is closed; before and past the cabinets' gap they are not.
    mapper, y = _tour(BASE)
    est = mapper.ml_particle().est

    def closed(past: int) -> bool:
        nodes = range(max(0, past - 8), past + 1)
        scans = [(est[n, :2], transform_points(est[n], mapper.nodes[n].points)) for n in nodes]
        return separated(scans, est[past - 1, :2], est[past, :2], radius=2.0)

    door, gap = int(np.argmax(y > 2.5)), int(np.argmax(y > 4.2))
    assert closed(door)
    assert not closed(gap)


def test_a_door_in_a_wall_is_walled_and_the_gap_between_two_cabinets_is_not() -> None:
    # The world's obstacle cells as the cloud: the door has 2 m of wall beyond each jamb, the cabinets' gap 0.5 m.
    occ = _world()
    h = occ.shape[0]
    rows, cols = np.nonzero(occ)
    cloud = np.column_stack([(cols + 0.5) * RES, (h - rows - 0.5) * RES])
    x = 0.5 * sum(DOOR)
    assert walled_gap(cloud, np.array([x, 2.0]), np.array([x, 3.0]), length=1.0)
    assert not walled_gap(cloud, np.array([x, 3.6]), np.array([x, 4.6]), length=1.0)
    assert walled_gap(cloud, np.array([x, 3.6]), np.array([x, 4.6]), length=0.4)  # a 0.4 m "wall" the cabinets hold
