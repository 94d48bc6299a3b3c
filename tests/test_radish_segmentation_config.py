"""benchmarks.mapping.radish_segmentation: a ``--laser-classifier`` model keeps the ``--set semantics.*`` overrides
(the held-out laser folds with CORR: before, the model replaced the whole semantics section and CORR was dropped)."""

from __future__ import annotations

from benchmarks.mapping.radish_segmentation import tour_config


def test_a_laser_model_keeps_the_semantics_overrides() -> None:
    overrides = {"semantics.appearance_region_correlation": 0.25, "semantics.appearance_correlation_length": 5.0,
                 "regions.door_stay_alpha": 10.0}
    cfg = tour_config(particles=3, seed=1, laser_model="fold.json", overrides=overrides)
    assert cfg.semantics.laser_classifier == "fold.json"
    assert cfg.semantics.appearance_region_correlation == 0.25
    assert cfg.semantics.appearance_correlation_length == 5.0
    assert cfg.regions.door_stay_alpha == 10.0
    assert cfg.particles.count == 3 and cfg.particles.seed == 1
    assert tour_config(particles=3, seed=1, overrides=overrides).semantics.laser_classifier == "builtin"


def _one_region(n: int):  # type: ignore[no-untyped-def]
    from benchmarks.mapping.radish_segmentation import DIGEST
    from mapping.semantic_map import SCHEMA, SemanticMap
    from mapping.semantics import default_semantic_model

    cats = default_semantic_model().category_names
    return SemanticMap.model_validate({
        "schema": SCHEMA, "provenance": {"version": "test", "seed": 0, "particles": 1, "config": {}, "input": DIGEST},
        "nodes": [{"id": k, "t": float(k), "pose": [0.0, 0.0, 0.0], "region": 0} for k in range(n)],
        "regions": [{"id": 0, "nodes": list(range(n)), "category": {c: 1.0 / len(cats) for c in cats},
                     "labels": {"unknown": 1.0}}],
        "region_edges": [], "particles": [{"id": 0, "weight": 1.0, "log_weight": 0.0, "regions": 1}]})


def test_the_brackets_categories_are_the_mappers_own_layer() -> None:
    # The perfect-segmentation bracket is the mapper's ceiling only if its regions get their categories from the
    # layer the mapper builds (τ 0.94, the correlation options, fed the same positions), not Fig. 4's independent
    # looks, which sharpen a room's category with every scan.
    from benchmarks.mapping.radish_segmentation import bracket_map
    from mapping.config import SemanticsConfig
    from mapping.semantics import FactorGraphSemantics
    from mapping.semantics.builtin import semantic_layer_factory

    cfg = SemanticsConfig(appearance_region_correlation=0.25, appearance_correlation_length=5.0)
    n = 30
    looks = [{"room": 0.8, "hallway": 0.05, "open_area": 0.15}] * n
    positions = [(0.3 * k, 0.0) for k in range(n)]
    layer = semantic_layer_factory(cfg)()
    assert isinstance(layer, FactorGraphSemantics)
    for k in range(n):
        layer.observe_position(k, *positions[k])
        layer.add_node(k, 0)
        layer.observe_builtin(k, "laser", looks[k])
    mapper = dict(zip(layer.categories, layer.category_distribution(0).tolist()))
    own = bracket_map(_one_region(n), [0] * n, set(), looks, semantics=cfg, positions=positions).regions[0].category
    independent = bracket_map(_one_region(n), [0] * n, set(), looks).regions[0].category
    assert all(abs(own[c] - mapper[c]) < 1e-12 for c in mapper)
    assert own["office"] < 0.35 < independent["office"]
