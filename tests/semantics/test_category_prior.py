"""semantics.category_prior (issue 19): P(C_r) fitted from the training floors' room frequencies, read by the
mapper's layers only when the option is 'fitted'; uniform (the paper's factor graph, no prior factor) otherwise."""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest

from benchmarks.mapping.fit_semantic_model import room_frequency_prior
from mapping.errors import InputError
from mapping.semantics import default_semantic_model
from mapping.semantics.model import parse_semantic_model
from mapping.simulation import generated_floor

from layer_helpers import mapper_layer

ROOM = {"room": 1.0, "hallway": 0.0, "open_area": 0.0}


def test_the_fitted_prior_is_the_add_one_room_frequency_of_the_floors() -> None:
    floors = [generated_floor(seed=s) for s in (200, 201)]
    cats = default_semantic_model().category_names
    counts = Counter(r.category for f in floors for r in f.rooms)
    prior = room_frequency_prior(floors, cats)
    total = sum(counts.values()) + len(cats)
    for c in cats:
        assert prior[c] == pytest.approx((counts[c] + 1) / total)
    assert sum(prior.values()) == pytest.approx(1.0)
    assert max(prior, key=prior.get) == counts.most_common(1)[0][0]  # type: ignore[arg-type]


def test_the_shipped_fitted_prior_is_the_training_floors_and_is_off_by_default() -> None:
    model = default_semantic_model()
    assert model.fitted_category_prior is not None
    expected = room_frequency_prior([generated_floor(seed=s) for s in range(200, 206)], model.category_names)
    for c, v in expected.items():
        assert model.fitted_category_prior[c] == pytest.approx(v, abs=1e-6)
    np.testing.assert_allclose(mapper_layer().model.prior, 1.0 / len(model.category_names))  # uniform: the default
    np.testing.assert_allclose(mapper_layer(category_prior="fitted").model.prior,
                               [model.fitted_category_prior[c] for c in model.category_names])


def test_a_region_without_evidence_reads_the_prior_and_room_regions_pass_the_cap() -> None:
    model = default_semantic_model()
    assert model.fitted_category_prior is not None
    top = max(model.fitted_category_prior, key=model.fitted_category_prior.get)  # type: ignore[arg-type]
    cats = mapper_layer().categories
    fitted = mapper_layer(category_prior="fitted")
    fitted.add_node(0, 0)
    p = fitted.category_distribution(0)
    assert cats[int(np.argmax(p))] == top
    np.testing.assert_allclose(p, [model.fitted_category_prior[c] for c in cats], atol=1e-9)
    # A region read as 'room' by every node: office ~0.27 (tied with lobby and conference room) uniform, first
    # by a clear margin with the prior.
    ratios = []
    for layer in (mapper_layer(), mapper_layer(category_prior="fitted")):
        for n in range(20):
            layer.add_node(n, 0)
            layer.observe_appearance(n, "laser", ROOM)
        q = np.sort(layer.category_distribution(0))
        ratios.append(q[-1] / q[-2])
    assert ratios[0] < 1.2 < 2.0 < ratios[1]


def test_fitted_without_a_fitted_prior_names_the_field() -> None:
    data = json.loads(default_semantic_model().to_json())
    data.pop("fitted_category_prior")
    data["categories"] = default_semantic_model().categories
    data.pop("vocabulary")
    with pytest.raises(InputError, match="fitted_category_prior"):
        parse_semantic_model(data).with_fitted_prior()


def test_a_malformed_fitted_prior_is_rejected_naming_the_field() -> None:
    data = json.loads(default_semantic_model().to_json())
    data["categories"] = default_semantic_model().categories
    data.pop("vocabulary")
    data["fitted_category_prior"] = {c: 0.5 for c in data["categories"]}
    with pytest.raises(InputError, match="fitted_category_prior.prior: row must sum to 1"):
        parse_semantic_model(data)


def test_unheard_category_prior_is_the_fitted_prior_where_nothing_was_heard_and_uniform_where_a_label_was() -> None:
    """semantics.unheard_category_prior: an unnamed region (room looks only) believes what category_prior='fitted'
    gives it; a region that heard "elevator lobby" (ρ 0.8) believes what the uniform prior gives it, so the rare
    category the narration named is not fought by the prior."""
    def regions(layer):  # type: ignore[no-untyped-def]
        for n in range(10):
            layer.add_node(n, 0)
            layer.observe_appearance(n, "laser", ROOM)
            layer.add_node(100 + n, 1)
            layer.observe_appearance(100 + n, "laser", ROOM)
        layer.observe_label(100, "elevator lobby", 0.8, key="utterance:0")
        return layer.category_distribution(0), layer.category_distribution(1)

    uniform, fitted = regions(mapper_layer()), regions(mapper_layer(category_prior="fitted"))
    unheard = regions(mapper_layer(unheard_category_prior=True))
    # (not to the digit: the marginal an outlier node draws from stays the model's, uniform-weighted)
    np.testing.assert_allclose(unheard[0], fitted[0], atol=1e-6)
    np.testing.assert_allclose(unheard[1], uniform[1], atol=1e-12)
    cats = mapper_layer().categories
    office, lobby = cats.index("office"), cats.index("elevator_lobby")
    assert unheard[0][office] > 0.45 > uniform[0][office]  # past the cap of a room-looking region
    assert unheard[1][lobby] > 0.8 > fitted[1][lobby]  # the heard lobby keeps the label's weight
    both = regions(mapper_layer(category_prior="fitted", unheard_category_prior=True))
    np.testing.assert_allclose(both[0], fitted[0], atol=1e-12)  # the fitted prior once, not twice
