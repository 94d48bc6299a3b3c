"""A step-1c merge of two regions that barely see each other is refused (merge.edge_covisible); pieces of one room
see each other and pass."""

from __future__ import annotations

import numpy as np
from two_room_world import REVISIT_PATH, drive, merged_back, two_rooms

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.merge_covisibility import region_covisibility, sees_each_other
from mapping.semantic_graph import SemanticGraphMapper

# Round room A, through the door (x 6.5, y 2.5-3.5) into room B, round it (test_covisible_merge.py's tour).
PATH = [(1.5, 1.5), (5.0, 1.5), (5.0, 4.0), (1.5, 4.0), (1.5, 3.0), (8.0, 3.0), (11.5, 1.5), (11.5, 4.5), (8.0, 4.5)]


def mapped_two_rooms(config: SemmapConfig) -> tuple[SemanticGraphMapper, list[int], list[int]]:
    """The two-room world driven along :data:`PATH` and mapped with ``config``; the mapper and the nodes in room A
    (x < 6 m) and in room B (x > 7.1 m), by the driven truth."""
    events, t, truth = drive(two_rooms()[0], PATH)
    mapper = SemanticGraphMapper(config).run(events)
    at = truth[np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3), 0]
    return mapper, [n for n in range(len(at)) if at[n] < 6.0], [n for n in range(len(at)) if at[n] > 7.1]


def test_two_rooms_joined_by_a_door_fail_the_gate_and_two_halves_of_one_room_pass() -> None:
    config = SemmapConfig(particles=ParticleConfig(count=2, seed=0))
    assert config.merge.edge_covisible is None
    mapper, room_a, room_b = mapped_two_rooms(config)
    p = mapper.ml_particle()
    half = len(room_a) // 2
    rooms = region_covisibility(p, room_a, room_b, evidence=mapper.evidence)
    halves = region_covisibility(p, room_a[:half], room_a[half:], evidence=mapper.evidence)
    assert rooms is not None and halves is not None
    assert rooms < 0.5 <= halves, (rooms, halves)  # 0.21 and 1.21 here: the door is on the path line
    assert not sees_each_other(p, room_a, room_b, threshold=0.5, evidence=mapper.evidence)
    assert sees_each_other(p, room_a[:half], room_a[half:], threshold=0.5, evidence=mapper.evidence)
    assert sees_each_other(p, room_a[:1], room_b, threshold=0.5, evidence=mapper.evidence)  # one node: not gated


def test_a_revisit_still_merges_back_with_the_gate() -> None:
    occ, rooms = two_rooms()
    events, t, truth = drive(occ, REVISIT_PATH, seed=1)
    cfg = SemmapConfig(particles=ParticleConfig(count=10, seed=0)).with_overrides(
        {"regions.alpha": 20.0, "merge.edge_covisible": 0.1})
    mapper = SemanticGraphMapper(cfg).run(events)
    merged = merged_back(mapper, t, truth, rooms["A"][2])
    assert merged, "no particle merged the revisit of room A into its first visit"
