"""The mapper with the factor-graph layer: built-in laser evidence, the no-double-counting rule, map export."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import ParticleConfig, SemanticsConfig, SemmapConfig, SimulationConfig
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantics import FactorGraphSemantics
from mapping.semantics.export import appearance_marginals
from mapping.simulation import generated_floor, simulate_tour

DIGEST = "sha256:" + "0" * 64


@pytest.fixture(scope="module")
def tour():
    cfg = SimulationConfig(tour_rooms=2, revisit_fraction=0.0, max_tour_length=45.0)
    return simulate_tour(generated_floor(seed=8), config=cfg, rng=np.random.default_rng(8))


def _map(events, **sem):
    cfg = SemmapConfig(particles=ParticleConfig(count=2), semantics=SemanticsConfig(**sem))
    return SemanticGraphMapper(cfg).run(events)


def test_tour_appearance_events_replace_the_builtin_laser(tour):
    events = [e for e in tour.events if e.type != "utterance"]
    with_builtin = _map(events)  # built-in laser on, but the tour carries laser events
    without = _map(events, laser_classifier=None)
    assert isinstance(with_builtin.particles[0].semantics, FactorGraphSemantics)
    for a, b in zip(with_builtin.particles, without.particles):
        assert a.topology.members == b.topology.members
        for r in a.topology.regions():
            np.testing.assert_allclose(a.semantics.category_distribution(r), b.semantics.category_distribution(r),
                                       atol=1e-12)


def test_builtin_laser_runs_when_the_tour_has_no_laser_events(tour):
    events = [e for e in tour.events if e.type not in ("utterance", "appearance")]
    on = _map(events)
    off = _map(events, laser_classifier=None)
    p_on, p_off = on.ml_particle(), off.ml_particle()
    r = p_on.topology.region_of[0]
    assert not np.allclose(p_on.semantics.category_distribution(r), 1 / 6)
    np.testing.assert_allclose(p_off.semantics.category_distribution(p_off.topology.region_of[0]),
                               p_off.semantics.model.prior, atol=1e-12)
    # The tour starts in the elevator lobby, then drives hallways: most nodes should look like hallway or room.
    app = p_on.semantics.appearance_distribution(len(on.nodes) // 2)
    assert abs(app.sum() - 1) < 1e-12
    doc = semantic_map(on, input_digest=DIGEST)
    for reg in doc.regions:
        assert set(reg.category) == set(p_on.semantics.categories)
        assert abs(sum(reg.category.values()) - 1) < 1e-9 and abs(sum(reg.labels.values()) - 1) < 1e-9


def test_hallway_regions_of_a_tour_end_hallway(tour):
    events = [e for e in tour.events if e.type != "utterance"]
    mapper = _map(events, laser_classifier=None)
    p = mapper.ml_particle()
    truth = [tour.truth[int(np.argmin([abs(t.t - n.t) for t in tour.truth]))].category for n in mapper.nodes]
    hall = p.semantics.categories.index("hallway")
    votes = []
    for r, members in p.topology.members.items():
        cats = [truth[n] for n in members]
        if len(members) >= 4 and cats.count("hallway") >= 0.8 * len(cats):  # (mostly) hallway nodes
            votes.append(int(np.argmax(p.semantics.category_distribution(r))) == hall)
    assert votes and np.mean(votes) >= 0.8


def test_per_node_appearance_marginals_on_request(tour):
    events = [e for e in tour.events if e.type != "utterance"]
    mapper = _map(events, laser_classifier=None)
    marg = appearance_marginals(mapper)
    assert sorted(marg) == [n.id for n in mapper.nodes]
    truth_app = {r.id: r.appearance for r in tour.floor.rooms}
    hits = []
    for n in mapper.nodes:
        p = marg[n.id]
        assert abs(sum(p.values()) - 1) < 1e-9
        rec = min(tour.truth, key=lambda t: abs(t.t - n.t))
        if rec.region in truth_app:
            hits.append(max(p, key=p.get) == truth_app[rec.region])
    assert np.mean(hits) >= 0.7
