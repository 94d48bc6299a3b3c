"""Pieces of one walled space merge at the end of the tour; two rooms joined by a door do not
(merge.covisible_space)."""

from __future__ import annotations

import numpy as np
from two_room_world import drive, two_rooms

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.covisible_merge import covisible_share, merge_covisible
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import Trace

# Round room A, through the door (x 6.5, y 2.5-3.5) into room B, round it.
PATH = [(1.5, 1.5), (5.0, 1.5), (5.0, 4.0), (1.5, 4.0), (1.5, 3.0), (8.0, 3.0), (11.5, 1.5), (11.5, 4.5), (8.0, 4.5)]


def test_a_room_cut_in_two_merges_back_and_stays_apart_from_the_next_room() -> None:
    config = SemmapConfig(particles=ParticleConfig(count=2, seed=0))
    assert config.merge.covisible_space is None
    events, t, truth = drive(two_rooms()[0], PATH)
    mapper = SemanticGraphMapper(config).run(events)
    p = mapper.ml_particle()
    at = truth[np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3), 0]
    room_a = [n for n in range(len(at)) if at[n] < 6.4]
    room_b = [n for n in range(len(at)) if at[n] > 6.6]
    topo = p.topology
    # One region per room first (the two rooms apart), then room A cut in two halves along the path, as eq. 6 cuts
    # a furnished room from inside.
    for nodes in (room_b, room_a[len(room_a) // 2 :]):
        topo.split(topo.region_of[nodes[0]], [n for n in nodes if topo.region_of[n] == topo.region_of[nodes[0]]])
    assert topo.region_of[room_a[0]] != topo.region_of[room_a[-1]] != topo.region_of[room_b[0]]
    on = config.with_overrides({"merge.covisible_space": 0.5})
    merged = merge_covisible(p, config=on, evidence=mapper.evidence, trace=Trace())
    assert merged >= 1
    assert len({topo.region_of[n] for n in room_a}) == 1  # room A whole again
    assert not {topo.region_of[n] for n in room_a} & {topo.region_of[n] for n in room_b}  # and apart from B


def test_the_share_is_one_for_two_halves_of_a_space_whose_nodes_all_see_each_other() -> None:
    ones = np.ones((3, 3))
    assert covisible_share(np.ones((3, 2)), ones, np.ones((2, 2))) == 1.0
    assert covisible_share(np.zeros((3, 2)), ones, np.ones((2, 2))) == 0.0
    assert covisible_share(np.ones((3, 1)), ones, np.ones((1, 1))) == 0.0  # a one-node region has no coherence
