"""New label values (issue 5): a room word outside the vocabulary that the curated table ties to a category grows
the layer's label set, and the layer is then the one a model file listing the word under that category gives."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mapping.semantics import FactorGraphSemantics, SemanticModel, default_semantic_model

CLASSES = ("room", "hallway", "open_area")
ATOL = 1e-12


def listing(extra: dict[str, list[str]]) -> SemanticModel:
    """The default model with ``extra`` words listed under their categories (a model file written that way)."""
    base = default_semantic_model()
    data = base.model_dump(by_alias=True)
    data["vocabulary"] = None
    data["categories"] = {c: list(ws) + extra.get(c, []) for c, ws in base.categories.items()}
    return SemanticModel.model_validate(data)


def assert_same_marginals(a: FactorGraphSemantics, b: FactorGraphSemantics, regions: set[int],
                          nodes: set[int] = frozenset()) -> None:  # type: ignore[assignment]
    assert a.labels == b.labels
    for r in regions:
        np.testing.assert_allclose(a.category_distribution(r), b.category_distribution(r), rtol=0, atol=ATOL)
        np.testing.assert_allclose(a.label_distribution(r), b.label_distribution(r), rtol=0, atol=ATOL)
    for n in nodes:
        np.testing.assert_allclose(a.appearance_distribution(n), b.appearance_distribution(n), rtol=0, atol=ATOL)


def test_grown_model_is_the_model_listing_the_word() -> None:
    base = default_semantic_model()
    assert "cafeteria" not in base.label_names and base.new_label_category("The  Cafeteria") is None
    assert base.new_label_category("cafeteria") == "lounge"
    assert base.new_label_category("kitchen") is None  # a vocabulary word
    assert base.new_label_category("zorblax") is None  # nothing we know
    grown = base.with_labels([("cafeteria", "lounge")])
    assert grown is base.with_labels([("Cafeteria", "lounge")])  # memoised: one child per parent and set
    assert base.with_labels([]) is base
    assert "cafeteria" not in base.label_names  # the parent is unchanged
    ref = listing({"lounge": ["cafeteria"]})
    assert grown.label_names == ref.label_names
    assert grown.categories == ref.categories
    np.testing.assert_array_equal(grown.label_table, ref.label_table)
    np.testing.assert_array_equal(grown.cooccurrence, ref.cooccurrence)
    assert grown.new_label_category("cafeteria") is None
    two = base.with_labels([("gym", "lounge"), ("cafeteria", "lounge")])
    assert two is base.with_labels([("cafeteria", "lounge"), ("gym", "lounge")])  # the set, not the order
    assert two.label_names == listing({"lounge": ["cafeteria", "gym"]}).label_names
    with pytest.raises(ValueError):
        grown.with_labels([("cafeteria", "lounge")])
    with pytest.raises(ValueError):
        base.with_labels([("canteen", "no_such_category")])
    with pytest.raises(ValueError):
        base.with_labels([("canteen", "lounge"), ("canteen", "lab")])


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([0.0, 0.6, 1.0]))
def test_growing_at_runtime_equals_a_model_listing_the_word(seed: int, tau: float) -> None:
    """The same random sequence of adds, appearance, region and place labels, splits, merges and retractions on a
    layer that grows "cafeteria" (and "boardroom") midway and on layers whose model file lists them from the start."""
    rng = np.random.default_rng(seed)
    grown = FactorGraphSemantics(appearance_correlation=tau)
    extra = {"cafeteria": "lounge", "boardroom": "conference_room"}
    refs = {  # one reference per subset of the new words its model file lists from the start
        listed: FactorGraphSemantics(listing({extra[w]: [w] for w in listed}), appearance_correlation=tau)
        for listed in (frozenset(), frozenset({"cafeteria"}), frozenset({"boardroom"}), frozenset(extra))
    }
    layers = (grown, *refs.values())
    named: dict[str, set[str]] = {}  # key → the new words its live factors name
    words = list(default_semantic_model().label_names)
    region_of: dict[int, int] = {}
    keys: list[str] = []
    next_region, next_node = 1, 0
    steps = int(rng.integers(10, 40))
    new_at = {int(rng.integers(steps)): "cafeteria", int(rng.integers(steps)): "Boardroom"}
    for step in range(steps):
        regions = sorted(set(region_of.values()))
        op = str(rng.choice(["add", "add", "app", "label", "place", "retract", "split", "merge"]))
        if step in new_at and region_of:
            op = "new"
        if op == "add" or not region_of:
            r = int(rng.choice(regions)) if regions and rng.random() < 0.7 else next_region
            next_region += r == next_region
            for s in layers:
                s.add_node(next_node, r)
            region_of[next_node] = r
            next_node += 1
        elif op == "app":
            n = int(rng.integers(next_node))
            probs = dict(zip(CLASSES, rng.dirichlet(np.ones(3)).tolist()))
            for s in layers:
                s.observe_appearance(n, "laser", probs)
        elif op in ("label", "place", "new"):
            n, key = int(rng.integers(next_node)), f"k{int(rng.integers(5))}"
            w = new_at[step] if op == "new" else str(rng.choice(words))
            rho = float(rng.uniform(0, 1))
            place = op == "place" or (op == "new" and rng.random() < 0.5)
            for s in layers:
                (s.observe_place_label if place else s.observe_label)(n, w, rho, key=key)
            keys.append(key)
            if op == "new":
                named.setdefault(key, set()).add(w.lower())
        elif op == "retract" and keys:
            key = str(rng.choice(keys))
            for s in layers:
                s.retract(key)
            keys = [k for k in keys if k != key]
            named.pop(key, None)
        elif op == "split":
            r = int(rng.choice(regions))
            members = [n for n, q in region_of.items() if q == r]
            if len(members) < 2:
                continue
            moved = [int(x) for x in rng.choice(members, size=int(rng.integers(1, len(members))), replace=False)]
            for s in layers:
                s.split(r, next_region, moved)
            for n in moved:
                region_of[n] = next_region
            next_region += 1
        elif op == "merge" and len(regions) >= 2:
            keep, absorb = (int(x) for x in rng.choice(regions, size=2, replace=False))
            for s in layers:
                s.merge(keep, absorb)
            for n, q in region_of.items():
                if q == absorb:
                    region_of[n] = keep
    # a new word is a label value while a live factor names it (wherever splits and merges moved the factor)
    observed = set().union(*named.values())
    base = set(default_semantic_model().label_names)
    assert set(grown.labels) - base == observed
    for w in observed:
        assert w in grown.model.categories[extra[w]]
    assert_same_marginals(grown, refs[frozenset(observed)], set(region_of.values()), set(region_of))


def _regions(sem: FactorGraphSemantics) -> None:
    for n in range(8):
        sem.add_node(n, 0 if n < 4 else 1)
        sem.observe_appearance(n, "laser", {"room": 0.7, "hallway": 0.2, "open_area": 0.1})


def test_grow_after_evidence_then_retract_restores_the_marginals() -> None:
    grown = FactorGraphSemantics(appearance_correlation=0.5)
    ref = FactorGraphSemantics(listing({"lounge": ["cafeteria"]}), appearance_correlation=0.5)
    for s in (grown, ref):
        _regions(s)
        s.observe_label(1, "kitchen", 0.7, key="a")
        s.observe_place_label(5, "office", 0.8, key="b")
    before = [grown.label_distribution(r) for r in (0, 1)]
    assert len(before[0]) == len(default_semantic_model().label_names)
    for s in (grown, ref):
        s.observe_place_label(2, "cafeteria", 0.9, key="c")
    assert_same_marginals(grown, ref, {0, 1}, set(range(8)))
    for key in ("a", "b"):  # factors observed before the growth
        for s in (grown, ref):
            s.retract(key)
        assert_same_marginals(grown, ref, {0, 1}, set(range(8)))
    for s in (grown, ref):
        s.retract("c")
    # no factor names it any more: the label set shrinks back, as if it had never been said
    assert grown.labels == default_semantic_model().label_names and grown.model is default_semantic_model()
    plain = FactorGraphSemantics(appearance_correlation=0.5)
    _regions(plain)
    assert_same_marginals(grown, plain, {0, 1}, set(range(8)))
    assert grown.state_token() == plain.state_token()


def test_growth_warns_once_per_layer_and_a_second_mention_adds_no_value(caplog: pytest.LogCaptureFixture) -> None:
    sem = FactorGraphSemantics()
    _regions(sem)
    n_labels = len(sem.labels)
    with caplog.at_level(logging.WARNING):
        sem.observe_label(1, "cafeteria", 0.8, key="a")
    assert "'cafeteria'" in caplog.text and "lounge" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        sem.observe_label(6, "Cafeteria", 0.8, key="b")
    assert caplog.text == ""
    assert len(sem.labels) == n_labels + 1 and sem.labels.count("cafeteria") == 1
    k = sem.labels.index("cafeteria")
    assert int(np.argmax(sem.label_distribution(0))) == k
    sem.observe_label(1, "zorblax", 0.8, key="z")  # not in the curated table: ignored, as before
    assert len(sem.labels) == n_labels + 1


def test_copies_and_separate_layers_share_the_grown_model_but_not_each_others_growth() -> None:
    a = FactorGraphSemantics()
    _regions(a)
    b, c = a.copy(), FactorGraphSemantics()
    _regions(c)
    token = a.state_token()
    a.observe_label(1, "cafeteria", 0.8, key="u")
    assert "cafeteria" not in b.labels and "cafeteria" not in c.labels  # no leak into copies or other mappers
    assert b.state_token() == token != a.state_token()
    np.testing.assert_array_equal(b.label_distribution(0), c.label_distribution(0))
    for s in (b, c):
        s.observe_label(1, "cafeteria", 0.8, key="u")
        assert s.model is a.model  # the same grown model object: identical states have identical tokens
        assert s.state_token() == a.state_token()
        np.testing.assert_array_equal(s.label_distribution(0), a.label_distribution(0))
    assert "cafeteria" not in default_semantic_model().label_names


def test_label_log_likelihood_of_a_new_word_does_not_grow_the_layer() -> None:
    sem = FactorGraphSemantics()
    ref = FactorGraphSemantics(listing({"lounge": ["cafeteria"]}))
    for s in (sem, ref):
        _regions(s)
        s.observe_label(2, "office", 0.6, key="a")
    token = sem.state_token()
    got = sem.label_log_likelihood(1, "cafeteria", 0.8)
    assert sem.state_token() == token and "cafeteria" not in sem.labels
    assert got is not None and got == pytest.approx(ref.label_log_likelihood(1, "cafeteria", 0.8), abs=ATOL)
    assert sem.label_log_likelihood(1, "zorblax", 0.8) is None
