"""semantics.appearance_smoothing (issue 19): a region whose nodes all look like an open area cannot outvote the
room's own "office" label, and ε bounds what one region's appearance says about its category."""

from __future__ import annotations

import numpy as np

from mapping.config import ParticleConfig, SemmapConfig
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantics import FactorGraphSemantics

from layer_helpers import mapper_layer

LASER_OPEN_AREA = {"room": 0.05, "hallway": 0.05, "open_area": 0.9}


def _office_region(layer: FactorGraphSemantics, nodes: int) -> np.ndarray:
    """office_g/0's region 15 in small: ``nodes`` open-area laser outputs and one "office" label (ρ 0.8)."""
    for n in range(nodes):
        layer.add_node(n, 0)
        layer.observe_appearance(n, "laser", LASER_OPEN_AREA)
    layer.observe_label(0, "office", 0.8, key="utterance:0")
    return layer.category_distribution(0)


def test_the_named_office_keeps_its_label_against_open_area_appearance() -> None:
    cats = mapper_layer().categories
    fitted = _office_region(mapper_layer(), 11)
    office, lab = cats.index("office"), cats.index("lab")
    # The fitted table (P(open_area | office) = 0.005, lab 0.73) outvotes the label: lab 0.53, office 0.06.
    assert cats[int(np.argmax(fitted))] == "lab" and fitted[lab] > 5 * fitted[office]
    smoothed = _office_region(mapper_layer(appearance_smoothing=0.15), 11)
    assert cats[int(np.argmax(smoothed))] == "office"  # office 0.40, lab 0.30
    assert smoothed[office] > 1.2 * smoothed[lab] and smoothed[office] > 6 * fitted[office]


def test_smoothing_bounds_the_appearance_odds_of_a_region_however_many_nodes() -> None:
    eps, classes = 0.15, 3
    bound = ((1 - eps) + eps / classes) / (eps / classes)
    for nodes in (1, 10, 100):
        layer = mapper_layer(appearance_smoothing=eps)
        for n in range(nodes):
            layer.add_node(n, 0)
            layer.observe_appearance(n, "laser", LASER_OPEN_AREA)
        p = layer.category_distribution(0)
        assert p.max() / p.min() <= bound * (1 + 1e-9)
        np.testing.assert_allclose(layer.model.appearance_table.sum(axis=1), 1.0, atol=1e-12)


def test_zero_is_the_fitted_table_and_particles_share_one_model() -> None:
    cfg = SemmapConfig(particles=ParticleConfig(count=3)).with_overrides({"semantics.appearance_smoothing": 0.15})
    layers = [p.semantics for p in SemanticGraphMapper(cfg).particles]
    assert all(isinstance(s, FactorGraphSemantics) and s.model is layers[0].model for s in layers)
    off = mapper_layer()
    assert off.model is mapper_layer(appearance_smoothing=0.0).model  # ε = 0: the default model object itself
    np.testing.assert_allclose(mapper_layer(appearance_smoothing=0.15).model.appearance_table,
                               0.85 * off.model.appearance_table + 0.05, atol=1e-12)


def test_smoothing_keeps_the_region_extent_cue() -> None:
    """With ε > 0 the mapper's layer still has every other ``semantics.*`` option: here the region extent cue, whose
    factor into C_r (``category_factors``' ``extent``) is the same as without smoothing."""
    factors = []
    for eps in (0.0, 0.15):
        layer = mapper_layer(appearance_smoothing=eps, region_extent_cue="builtin")
        for n in range(5):
            layer.add_node(n, 0)
            layer.observe_appearance(n, "laser", LASER_OPEN_AREA)
            layer.observe_extent(n, 60.0)
        f = layer.category_factors(0)
        assert f is not None
        factors.append(f["extent"])
    assert np.ptp(factors[0]) > 0.1  # the cue says something about a 60 m² region
    np.testing.assert_allclose(factors[1], factors[0], atol=1e-12)
