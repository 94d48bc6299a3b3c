"""A one-node region behind a door reads its categories with the place it opens off (regions.door_stay_peek_borrow)."""

from __future__ import annotations

import numpy as np
from test_peek_regions import MOUTH, PATH, hall_with_dead_end
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantics import FactorGraphSemantics, default_semantic_model


def _peeked_categories(config: SemmapConfig, seed: int) -> tuple[bool, str, str, float]:
    """Whether the node in the dead end's mouth is a region alone; its region's most likely category, the hall's
    (the region of the node before it) and the peeked region's probability of the hall's category."""
    events, t, truth = drive(hall_with_dead_end(), PATH)
    mapper = SemanticGraphMapper(config.with_overrides({"particles.seed": seed})).run(events)
    idx = np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)
    (inside,) = (int(n) for n in np.flatnonzero(truth[idx, 1] < MOUTH))
    p = mapper.ml_particle()
    region, hall = p.topology.region_of[inside], p.topology.region_of[inside - 1]
    cats = p.semantics.categories
    own, near = p.semantics.category_distribution(region), p.semantics.category_distribution(hall)
    alone = p.topology.members[region] == [inside]
    return alone, cats[int(np.argmax(own))], cats[int(np.argmax(near))], float(own[int(np.argmax(near))])


def test_the_node_peeked_into_takes_the_category_of_the_hall_it_opens_off() -> None:
    # With regions.door_stay_peek the node in the dead end's mouth is a region of one node at seeds 1 and 2, its
    # categories read off one scan facing the dead end (most likely "office", the hall "lab"); borrowing, it reads
    # the hall's evidence with its own and its most likely category is the hall's.
    peek = SemmapConfig(particles=ParticleConfig(count=3)).with_overrides({
        "regions.door_stay_alpha": 10.0, "regions.door_stay_rejoin": 0.5, "merge.overlap": 1.0,
        "merge.adjacent_overlap": None, "regions.door_stay_peek": True})  # fmt: skip
    assert peek.regions.door_stay_peek_borrow is False
    for seed in (1, 2):
        alone, own, hall, _ = _peeked_categories(peek, seed)
        assert alone and own != hall, (seed, own, hall)
        alone, own, hall, p_hall = _peeked_categories(peek.with_overrides({"regions.door_stay_peek_borrow": True}), seed)
        assert alone and own == hall and p_hall > 0.4, (seed, own, hall, p_hall)


def _layer() -> FactorGraphSemantics:
    """Three hall nodes (hallway-like laser outputs) in region 0, one flat-output node in region 1."""
    layer = FactorGraphSemantics(default_semantic_model())
    hallway, flat = {"room": 0.05, "hallway": 0.9, "open_area": 0.05}, {"room": 0.4, "hallway": 0.3, "open_area": 0.3}
    for n, (region, probs) in enumerate([(0, hallway)] * 3 + [(1, flat)]):
        layer.add_node(n, region)
        layer.observe_builtin(n, "laser", probs)
    return layer


def test_a_borrowed_belief_is_the_union_s_and_ends_when_the_borrower_grows() -> None:
    layer = _layer()
    assert int(np.argmax(layer.category_distribution(1))) != layer.categories.index("hallway")
    merged = layer.copy()
    merged.merge(0, 1)
    layer.borrow(1, 0)
    assert np.allclose(layer.category_distribution(1), merged.category_distribution(0), atol=1e-12)
    assert np.allclose(layer.category_distribution(0), _layer().category_distribution(0), atol=1e-12)  # lender as is
    layer.merge(2, 0)  # the lender is absorbed: the borrower follows it to the region that kept it
    assert np.allclose(layer.category_distribution(1), merged.category_distribution(0), atol=1e-12)
    layer.add_node(9, 1)  # the borrower gains a node: its own evidence from now on
    alone = _layer()
    alone.add_node(9, 1)
    assert np.allclose(layer.category_distribution(1), alone.category_distribution(1), atol=1e-12)
