"""merge.hallway_gap: a room region and a corridor region the laser looks tell apart do not merge; pieces of one room
(beliefs spread over the room categories) and regions of one node do; with merge.hallway_gap_covisible, only when the
two regions also barely see each other."""

from __future__ import annotations

from test_merge_covisibility import mapped_two_rooms

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.hallway_merge import hallway_belief, hallway_conflict, hallway_refused
from mapping.filter.merge_covisibility import region_covisibility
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


def test_with_hallway_gap_covisible_the_gap_refuses_only_regions_that_do_not_see_each_other() -> None:
    """merge.hallway_gap_covisible: the laser's hallway gap refuses a merge only when the geometry disagrees too (the
    co-visible share of the real driven two-room world: two halves of one room see each other, two rooms through a
    door barely)."""
    config = SemmapConfig(particles=ParticleConfig(count=2, seed=0))
    assert config.merge.hallway_gap_covisible is None
    mapper, room_a, room_b = mapped_two_rooms(config)
    p = mapper.ml_particle()
    half = len(room_a) // 2

    def halves() -> float | None:
        return region_covisibility(p, room_a[:half], room_a[half:], evidence=mapper.evidence)

    def rooms() -> float | None:
        return region_covisibility(p, room_a, room_b, evidence=mapper.evidence)

    layer = _layer()
    sizes = (9, 6)  # corridor region 0 against office region 1: a hallway conflict at gap 0.5
    assert hallway_refused(layer, 0, 1, sizes=sizes, gap=0.5)  # the gap alone (cat23's rule)
    assert not hallway_refused(layer, 0, 1, sizes=sizes, gap=0.5, covisible=0.5, share=halves)  # same space
    assert hallway_refused(layer, 0, 1, sizes=sizes, gap=0.5, covisible=0.5, share=rooms)  # through a door only
    assert not hallway_refused(layer, 0, 1, sizes=sizes, gap=0.5, covisible=0.5, share=lambda: None)  # one node
    assert not hallway_refused(layer, 1, 2, sizes=(6, 4), gap=0.5, covisible=0.5, share=rooms)  # no hallway gap
