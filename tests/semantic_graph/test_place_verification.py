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


def test_chain_and_ambiguity_alone_pass_a_low_scoring_revisit_and_refuse_a_look_alike() -> None:
    """``place_recognition.submap_tests = "chain_ambiguity"``: FR clinic's right return closure 448-1333 (submap score
    0.27, 6 % free-space conflict, a chain of 4 agreeing scans, unambiguous) passes, a look-alike with no chain or an
    equal second peak does not; with every test (the default) the revisit is refused too."""
    from mapping.filter.closure_submaps import SubmapVerdict
    from mapping.filter.place_verification import passes

    revisit = SubmapVerdict(0.27, 4, 0.30, 0.20, 0.06, 0.11, "submap score 0.27 < 0.50; free-space conflict 0.06 > 0.05")
    no_chain = SubmapVerdict(0.27, 0, 0.27, 0.20, 0.02, 0.02, "chain of 0 agreeing nodes < 3")
    twin = SubmapVerdict(0.55, 5, 0.26, 0.26, 0.01, 0.01, "ambiguous: second peak 0.260 vs 0.260")
    cfg = SemmapConfig().with_overrides({"place_recognition.submap_tests": "chain_ambiguity"})
    assert passes(revisit, cfg) and not passes(no_chain, cfg) and not passes(twin, cfg)
    assert not passes(revisit, SemmapConfig())
