"""Appearance proposals verified against local submaps (``place_recognition.submap_fitness``, issue 18 items 1-2):
a look-alike room that place recognition proposes is refused before it becomes a constraint."""

from __future__ import annotations

import numpy as np
from loop_worlds import TWIN_B, twin_path, twin_rooms
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import EventLog, MatchChecked


def test_a_look_alike_room_proposed_by_appearance_is_refused_by_its_submaps() -> None:
    """Two identical rooms at the ends of a 30 m corridor: place recognition joins them in every particle; with
    its proposals verified against local submaps (the corridor outside each room differs), no particle does, and
    the converged appearance matches that joined them before are still proposed and converge (the test refuses
    them, not the scan match)."""
    events, t, truth = drive(twin_rooms(), twin_path())

    def run(**options: object) -> tuple[SemanticGraphMapper, np.ndarray, EventLog]:
        log = EventLog()
        cfg = SemmapConfig(particles=ParticleConfig(count=3, seed=0))
        mapper = SemanticGraphMapper(cfg.with_overrides({"place_recognition.enabled": True, **options}),
                                     observers=[log])
        mapper.run(events)
        return mapper, truth[np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)], log

    def joins(mapper: SemanticGraphMapper, at: np.ndarray) -> list[bool]:
        in_a, in_b = at[:, 0] < 6.5, at[:, 0] > TWIN_B
        return [any((in_a[a] and in_b[b]) or (in_b[a] and in_a[b])
                    for f in p.poses.factors if f.kind == "constraint" for a, b in [f.keys])
                for p in mapper.particles]  # fmt: skip

    def converged_joins(log: EventLog, at: np.ndarray) -> int:
        in_a, in_b = at[:, 0] < 6.5, at[:, 0] > TWIN_B
        return sum(1 for e in log.events if isinstance(e, MatchChecked) and e.converged and e.source.startswith("place")
                   and ((in_a[e.ref_node] and in_b[e.cur_node]) or (in_b[e.ref_node] and in_a[e.cur_node])))

    naive, at, _ = run()
    assert all(joins(naive, at)), "the world must be a trap: place recognition joins A and B"
    verified, at, log = run(**{"place_recognition.submap_fitness": 0.6})
    assert converged_joins(log, at) > 0
    assert not any(joins(verified, at))
