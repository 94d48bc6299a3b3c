"""Appearance proposals already refused are not proposed again (``place_recognition.remember_refusals``, issue 18's
speed clause)."""

from __future__ import annotations

import numpy as np
from loop_worlds import ring_corridor
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.edges import EdgeProposals
from mapping.filter.place_memory import RefusedPlaces
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import Trace

# Twice around the ring: the second lap proposes pairs again once their submaps are whole.
LAP = [(1.5, 13.5), (19.5, 13.5), (19.5, 1.5), (1.5, 1.5)]
RING_PATH = [(4.0, 1.5), (1.5, 1.5), *LAP, *LAP]
# Appearance proposes every region it can (any descriptor distance), so look-alikes are proposed and refused.
LOOSE = {"place_recognition.enabled": True, "place_recognition.max_distance": 1.0, "place_recognition.candidates": 10,
         "place_recognition.min_separation": 1, "place_recognition.submap_fitness": 0.5,
         "place_recognition.submap_tests": "chain_ambiguity"}  # fmt: skip


def test_a_refusal_is_remembered_once_both_submaps_are_whole() -> None:
    memory = RefusedPlaces()
    memory.refuse(50, 10, nodes=60, submap_nodes=10)  # node 59 is the last: 50's submap reaches 60, not yet recorded
    assert (50, 10) not in memory
    memory.refuse(50, 10, nodes=61, submap_nodes=10)
    assert (50, 10) in memory


def test_pairs_refused_before_are_not_proposed_again() -> None:
    """After two laps, the mapper remembers refused pairs; the appearance proposals of the particle's regions then
    include some of them with the option off and none with it on, and every other appearance pair stays."""
    events, _, _ = drive(ring_corridor(), RING_PATH)
    cfg = SemmapConfig(particles=ParticleConfig(count=1, seed=0)).with_overrides(
        {**LOOSE, "place_recognition.remember_refusals": "any"})
    mapper = SemanticGraphMapper(cfg)
    for ev in events:
        mapper.push(ev)
    refused = mapper.evidence.refused_places
    assert refused.pairs
    p = mapper.particles[0]

    def appearance(config: SemmapConfig) -> set[tuple[int, int, int]]:
        proposer = EdgeProposals(config, mapper.evidence, Trace())
        out: set[tuple[int, int, int]] = set()
        for ri in p.topology.regions():
            rnd = proposer.propose(p, ri, rng=np.random.default_rng(0), exclude_current=False, merge=False,
                                   at_finish=False)
            out |= {(ri, *rnd.ends[rj]) for rj, s in rnd.sources.items() if s.startswith("place")}
        return out

    free = appearance(cfg.with_overrides({"place_recognition.remember_refusals": None}))
    kept = appearance(cfg)
    assert any((ni, nj) in refused for _, ni, nj in free)
    assert not any((ni, nj) in refused for _, ni, nj in kept)
    assert {c for c in free if (c[1], c[2]) not in refused} <= kept


def test_the_memory_is_off_by_default() -> None:
    assert SemmapConfig().place_recognition.remember_refusals is None
