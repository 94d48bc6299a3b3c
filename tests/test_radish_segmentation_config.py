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
