"""The mapper's observers (mapping/trace.py): a short simulated tour reports every kind of step, the events agree
with the map they describe, and watching changes nothing."""

from __future__ import annotations

import hashlib
import typing
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from mapping import trace
from mapping.config import ParticleConfig, SemmapConfig, SimulationConfig
from mapping.io.sources import open_events
from mapping.map_export import semantic_map
from mapping.pipeline import map_path
from mapping.semantic_graph import SemanticGraphMapper
from mapping.simulation import generated_floor, simulate_tour
from mapping.trace import (
    BisectionProposed, ClauseGrounded, ClauseGroundingStarted, EdgesAccepted, EdgesProposed, EventLog, MatchChecked,
    NodeAdded, ParticleWeighted, ProposalRoundDone, ReferentsScored, RegionsMerged, Resampled,
)  # fmt: skip

CONFIG = SemmapConfig(particles=ParticleConfig(count=6, seed=0))


@pytest.fixture(scope="module")
def tour(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Generated floor 1, three rooms (seed 1): 60 nodes, narration, a few resamplings and merges."""
    out = tmp_path_factory.mktemp("tour") / "small3"
    simulated = simulate_tour(generated_floor(seed=1), config=SimulationConfig(tour_rooms=3), rng=np.random.default_rng(1))
    simulated.write(out)
    return out


@pytest.fixture(scope="module")
def observed(tour: Path) -> tuple[SemanticGraphMapper, list[trace.MapperEvent]]:
    log = EventLog()
    mapper, _ = map_path(tour, config=CONFIG, observers=[log])
    return mapper, log.events


def _fingerprint(mapper: SemanticGraphMapper) -> str:
    """Every particle's topology, estimates, weights and beliefs, and the exported map."""
    h = hashlib.sha256()
    for p in mapper.particles:
        t = p.topology
        h.update(repr((p.id, t.region_of, sorted(t.members.items()), sorted(t.accepted), p.log_weight, p.cumulative,
                       p.edges_tried, p.edges_accepted, p.merges)).encode())
        h.update(np.ascontiguousarray(p.est).tobytes())
        for r in sorted(t.members):
            h.update(np.asarray(p.semantics.category_distribution(r)).tobytes())
            h.update(np.asarray(p.semantics.label_distribution(r)).tobytes())
    h.update(semantic_map(mapper, input_digest="sha256:" + "0" * 64).model_dump_json().encode())
    return h.hexdigest()


def test_every_kind_of_step_is_reported(observed: tuple[SemanticGraphMapper, list[trace.MapperEvent]]) -> None:
    mapper, events = observed
    kinds = Counter(type(e) for e in events)
    # Every event type the module declares; the robust back end's, the heading test's and the finish rescore's (off
    # by default): test_robust_backend.py, test_heading_check.py, test_finish_rescore.py; the revisit weight's (off):
    # test_revisit_weight.py; the closure sharing's (off): test_closure_sharing.py.
    off = {trace.ClosuresRevised, trace.ClosureRefused, trace.MapRescored, trace.RevisitWeighted, trace.ClosureShared}
    assert set(kinds) == set(typing.get_args(trace.MapperEvent)) - off
    assert kinds[NodeAdded] == len(mapper.nodes)
    assert kinds[ParticleWeighted] == len(mapper.nodes) * CONFIG.particles.count
    assert kinds[Resampled] == mapper.resamples
    assert {e.outcome for e in events if isinstance(e, BisectionProposed)} == {"accepted", "rejected", "small_side"}
    assert kinds[EdgesProposed] == kinds[EdgesAccepted] == kinds[ProposalRoundDone]
    assert kinds[ClauseGroundingStarted] == kinds[ClauseGrounded]


def test_events_describe_the_map(observed: tuple[SemanticGraphMapper, list[trace.MapperEvent]]) -> None:
    """Each step's event agrees with what the step did: nodes in order, eq. 6 outcomes against their draws' inputs,
    rounds that match exactly their sampled edges, lineages that end in the final particles' counters."""
    mapper, events = observed
    cfg = CONFIG.regions
    assert [e.node for e in events if isinstance(e, NodeAdded)] == list(range(len(mapper.nodes)))
    n = CONFIG.particles.count
    tried, accepted, merges = [0] * n, [0] * n, [0] * n  # along each lineage
    open_round: dict[int, EdgesProposed] = {}
    for e in events:
        if isinstance(e, BisectionProposed):
            assert 0.0 <= e.probability <= 1.0 and set(e.moved) < set(e.members)
            small = min(len(e.moved), len(e.members) - len(e.moved)) < cfg.min_nodes
            assert (e.outcome == "small_side") == small
            assert (e.created is not None) == (e.outcome == "accepted")
        elif isinstance(e, EdgesProposed):
            assert e.particle not in open_round
            open_round[e.particle] = e
            probs = dict(e.candidates)
            assert set(e.drawn) <= set(probs) and list(e.sampled) == list(e.drawn[: CONFIG.edges.max_proposals])
            assert [probs[r] for r in e.drawn] == sorted((probs[r] for r in e.drawn), reverse=True)
            assert e.excluded not in probs and e.region not in probs
        elif isinstance(e, MatchChecked) and e.proposal == "edge":
            assert e.other in open_round[e.particle].sampled and e.region == open_round[e.particle].region
            tried[e.particle] += 1
        elif isinstance(e, EdgesAccepted):
            r = open_round[e.particle]
            assert set(e.accepted) | set(e.inconsistent) <= set(r.sampled)
            accepted[e.particle] += len(e.accepted)
        elif isinstance(e, RegionsMerged):
            assert open_round[e.particle].merge
            merges[e.particle] += 1
        elif isinstance(e, ProposalRoundDone):
            assert open_round.pop(e.particle).region == e.region
        elif isinstance(e, Resampled):
            assert len(e.parents) == n
            tried, accepted, merges = ([c[i] for i in e.parents] for c in (tried, accepted, merges))
    assert not open_round
    assert tried == [p.edges_tried for p in mapper.particles]
    assert accepted == [p.edges_accepted for p in mapper.particles]
    assert merges == [p.merges for p in mapper.particles]
    for e in events:
        if isinstance(e, ReferentsScored):
            assert e.combos and len(e.phi) == len(e.regions) == len(e.centroids)
            assert all(len(c.scores) == len(c.never) == len(e.regions) for c in e.combos)
            if e.exclude_current:
                assert e.phi[e.regions.index(e.current)] == 0.0
    grounded = [e for e in events if isinstance(e, ClauseGrounded)]
    assert {e.key for e in grounded} <= set(mapper.narration.heard)  # type: ignore[union-attr]


def test_watching_changes_no_map(tour: Path, observed: tuple[SemanticGraphMapper, list[trace.MapperEvent]]) -> None:
    plain, _ = map_path(tour, config=CONFIG)
    assert not plain.trace  # no observers: nothing is built
    assert _fingerprint(plain) == _fingerprint(observed[0])


def test_an_observer_can_be_any_callable(tour: Path) -> None:
    """A plain function observes as well as an object; several observers see the same events in the same order."""
    seen: list[trace.MapperEvent] = []
    log = EventLog()
    mapper = SemanticGraphMapper(CONFIG, observers=[seen.append, log])
    for event in open_events(tour):
        mapper.push(event)
        if len(mapper.nodes) >= 10:
            break
    assert seen and seen == log.events
