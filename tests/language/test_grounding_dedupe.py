"""Grounding each distinct particle state once and replaying it on identical particles changes nothing:
the same label factors (keys, messages, order), groundings and marginals in every particle, bit for bit."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import mapping.language.grounding as grounding
from mapping.config import LanguageConfig, ParticleConfig, PoseGraphConfig, SemmapConfig
from mapping.filter.particle import Particle
from mapping.pipeline import map_path
from mapping.filter.pose_graph import PoseGraph
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantics import FactorGraphSemantics
from mapping.filter.topology import Topology
from mapping.trace import ClauseGrounded, EventLog

HALL = {"hallway": 0.8, "room": 0.1, "open_area": 0.1}


@pytest.fixture(scope="module")
def tour(small_tour: Callable[[int], Path]) -> Path:
    return small_tour(3)


def _layer() -> FactorGraphSemantics:
    sem = FactorGraphSemantics()
    for n in range(6):
        sem.add_node(n, 0 if n < 3 else 1)
        sem.observe_appearance(n, "laser", HALL)
    return sem


def test_state_token_tells_identical_layers_from_different_ones() -> None:
    a = _layer()
    b = a.copy()
    assert a.state_token() == b.state_token()
    assert a.state_token() == _layer().state_token()  # the same observations, built separately
    a.observe_label(4, "kitchen", 0.8, key="u:0")
    assert a.state_token() != b.state_token()
    b.observe_label(4, "kitchen", 0.8, key="u:0")
    assert a.state_token() == b.state_token()
    b.observe_label(4, "kitchen", 0.8, key="u:1")  # the same factor under another key
    assert a.state_token() != b.state_token()
    c, d = a.copy(), a.copy()
    c.observe_appearance(1, "laser", HALL)
    assert c.state_token() != d.state_token()
    d.observe_appearance(1, "camera", HALL)  # the same numbers from another source
    assert c.state_token() != d.state_token()
    e, f = a.copy(), a.copy()
    e.observe_place_label(1, "office", 0.8, key="u:2")
    assert e.state_token() != f.state_token()
    f.observe_label(1, "office", 0.8, key="u:2")  # a region label is not a place label
    assert e.state_token() != f.state_token()
    g, h = a.copy(), a.copy()
    g.split(1, 7, [5])
    h.split(1, 7, [4])
    assert g.state_token() != h.state_token()
    g2, h2 = a.copy(), a.copy()
    g2.merge(0, 1)
    h2.merge(1, 0)
    assert g2.state_token() != h2.state_token()


def test_identical_groups_compare_poses_topology_and_layer() -> None:
    def particle(pid: int) -> Particle:
        topo = Topology()
        regions = [topo.new_region(), topo.new_region()]
        for n in range(6):
            topo.add_node(n, regions[n >= 3])
        est = np.column_stack([np.arange(6.0), np.zeros(6), np.zeros(6)])
        return Particle(id=pid, topology=topo, poses=PoseGraph(config=PoseGraphConfig()), semantics=_layer(), est=est)

    ps = [particle(i) for i in range(5)]
    ps[1].topology.accept_edge(0, 1)
    ps[2].est[5, 2] = 1e-12
    ps[3].semantics.observe_label(0, "kitchen", 0.5, key="u:9")
    assert grounding.identical_groups(ps) == [[0, 4], [1], [2], [3]]


def _run(tour: Path, language: LanguageConfig, dedupe: bool) -> tuple[SemanticGraphMapper, list[ClauseGrounded]]:
    """The mapped tour and every clause grounding it reported (mapping.trace), with dedupe on or off."""
    log = EventLog()
    language = language.model_copy(update={"dedupe_grounding": dedupe})
    cfg = SemmapConfig().model_copy(update={"particles": ParticleConfig(count=6, seed=0), "language": language})
    mapper, _ = map_path(tour, config=cfg, observers=[log])
    return mapper, [e for e in log.events if isinstance(e, ClauseGrounded)]


@pytest.mark.parametrize("language", [LanguageConfig(), LanguageConfig(egocentric_place=True)],
                         ids=["default", "egocentric_place"])
def test_dedupe_gives_every_particle_the_same_factors_and_groundings(tour: Path, language: LanguageConfig) -> None:
    on, grounded_on = _run(tour, language, True)
    off, grounded_off = _run(tour, language, False)
    heard = off.narration.heard  # type: ignore[attr-defined]
    assert any(h.parse.kind == "allocentric" for h in heard.values())
    assert any(h.parse.kind == "egocentric" for h in heard.values())
    assert len(grounded_on) < len(grounded_off)  # identical particles were grounded once (else this shows nothing)
    assert len(on.particles) == len(off.particles)
    for key, h_off in heard.items():
        h_on = on.narration.heard[key]  # type: ignore[attr-defined]
        assert list(h_on.groundings) == list(h_off.groundings)
        for pid, gs in h_off.groundings.items():
            got = h_on.groundings[pid]
            assert [(g.label, list(g.regions.items()), g.skipped) for g in got] == \
                [(g.label, list(g.regions.items()), g.skipped) for g in gs]
            assert all(a is not b for a, b in zip(got, gs))
    groundings = [g for h in on.narration.heard.values() for gs in h.groundings.values() for g in gs]  # type: ignore[attr-defined]
    assert len({id(g) for g in groundings}) == len(groundings)  # every particle holds its own ClauseGroundings
    for p_on, p_off in zip(on.particles, off.particles):
        assert p_on.id == p_off.id
        assert p_on.topology.region_of == p_off.topology.region_of
        assert np.array_equal(p_on.est, p_off.est)
        assert (p_on.log_weight, p_on.cumulative) == (p_off.log_weight, p_off.cumulative)
        s_on, s_off = p_on.semantics, p_off.semantics
        assert isinstance(s_on, FactorGraphSemantics) and isinstance(s_off, FactorGraphSemantics)
        for n in range(len(on.nodes)):
            a, b = s_on.labels_at(n), s_off.labels_at(n)
            assert [k for k, _ in a] == [k for k, _ in b]
            assert all(np.array_equal(x, y) for (_, x), (_, y) in zip(a, b))
        for r in p_off.topology.regions():
            assert np.array_equal(s_on.label_distribution(r), s_off.label_distribution(r))
            assert np.array_equal(s_on.category_distribution(r), s_off.category_distribution(r))
        assert s_on.state_token() == s_off.state_token()


def test_grounding_events_come_for_every_particle_only_with_dedupe_off(tour: Path) -> None:
    """The diagnostics benchmarks record every particle's clauses from the grounding events, and turn
    ``dedupe_grounding`` off for it: with it on, identical particles are not grounded again and get no event."""
    for dedupe in (True, False):
        mapper, events = _run(tour, LanguageConfig(), dedupe)
        seen: dict[str, set[int]] = {}
        for e in events:
            seen.setdefault(e.key, set()).add(e.particle)
        usable = [k for k, h in mapper.narration.heard.items() if h.parse.usable]  # type: ignore[union-attr, attr-defined]
        everyone = {p.id for p in mapper.particles}
        assert usable
        if dedupe:
            assert any(seen.get(k, set()) != everyone for k in usable)
        else:
            assert all(seen[k] == everyone for k in usable)
