"""merge.hallway_gap: a room region and a corridor region the laser looks tell apart do not merge; pieces of one room
(beliefs spread over the room categories) and regions of one node do."""

from __future__ import annotations

from mapping.config import SemmapConfig
from mapping.filter.hallway_merge import hallway_belief, hallway_conflict
from mapping.semantics import FactorGraphSemantics, default_semantic_model

ROOM = {"room": 0.65, "hallway": 0.2, "open_area": 0.15}  # the held-out Freiburg laser fold's typical office look
OPEN = {"room": 0.45, "hallway": 0.1, "open_area": 0.45}  # a furnished room read half as open area
HALL = {"room": 0.2, "hallway": 0.65, "open_area": 0.15}


def _layer() -> FactorGraphSemantics:
    cfg = SemmapConfig().semantics
    layer = FactorGraphSemantics(default_semantic_model(), appearance_correlation=cfg.appearance_correlation,
                                 appearance_outliers=cfg.appearance_outliers)
    looks = [(0, HALL, 8), (0, ROOM, 1), (1, ROOM, 5), (1, HALL, 1), (2, OPEN, 4), (3, ROOM, 1)]
    node = 0
    for region, probs, count in looks:
        for _ in range(count):
            layer.add_node(node, region)
            layer.observe_builtin(node, "laser", probs)
            node += 1
    return layer


def test_a_corridor_and_a_room_conflict_and_pieces_of_one_room_do_not() -> None:
    assert SemmapConfig().merge.hallway_gap is None
    layer = _layer()
    corridor, office, furnished, one = (hallway_belief(layer, g) for g in range(4))
    assert corridor > 0.8 and max(office, furnished) < 0.2, (corridor, office, furnished)
    assert hallway_conflict(layer, 0, 1, sizes=(9, 6), gap=0.5)
    assert hallway_conflict(layer, 2, 0, sizes=(4, 9), gap=0.5)
    assert not hallway_conflict(layer, 1, 2, sizes=(6, 4), gap=0.5)  # office vs furnished room: both rooms
    assert not hallway_conflict(layer, 0, 3, sizes=(9, 1), gap=0.5)  # one node: not gated
