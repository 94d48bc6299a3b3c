"""Training floors with wide halls (``laser_training.wide_hall_maps``): a hall as wide as an open area reads as a
hallway only for a model that saw such halls (freiburg-101's ~8.8 m hall, benchmarks/results/notes/laser-classifier.md)."""

from __future__ import annotations

import numpy as np

from mapping.config import SimulationConfig
from mapping.semantics.laser_data import CLASSES, from_floor
from mapping.semantics.laser_features import FEATURE_NAMES
from mapping.semantics.laser_training import WIDE_HALL_WIDTH, labelled_scans, wide_hall_maps
from mapping.semantics.scene_classifier import fit_linear_classifier
from mapping.simulation.generated_floor import generated_floor

CFG = SimulationConfig()


def _hallway_recall(train: list, test: list, rng: np.random.Generator) -> tuple[float, float]:
    x, y, _ = labelled_scans(train, per_map=150, config=CFG, rng=rng)
    clf = fit_linear_classifier(x, y, kind="laser", classes=list(CLASSES), feature_names=list(FEATURE_NAMES))
    xt, yt, _ = labelled_scans(test, per_map=200, config=CFG, rng=rng)
    pred = clf.predict(xt)
    hall = [p == "hallway" for p, t in zip(pred, yt) if t == "hallway"]
    return float(np.mean(hall)), float(np.mean([p == t for p, t in zip(pred, yt)]))


def test_wide_hall_floors_teach_a_hall_as_wide_as_an_open_area():
    """Held-out wide-hall floor (seed 310): default floors only → its halls read as open areas; with the wide-hall
    training floors (other seeds) → hallways, while a default held-out floor stays right."""
    assert WIDE_HALL_WIDTH[0] >= 6.0 >= 2.0 * 2.4
    default = [from_floor(generated_floor(seed=s)) for s in (1, 2)]
    held_wide = [from_floor(generated_floor(seed=310, hall_width=WIDE_HALL_WIDTH))]
    held_default = [from_floor(generated_floor(seed=3))]
    before, _ = _hallway_recall(default, held_wide, np.random.default_rng(0))
    after, _ = _hallway_recall(default + wide_hall_maps(range(300, 302)), held_wide, np.random.default_rng(0))
    assert before < 0.3 and after > 0.7, (before, after)
    hall, acc = _hallway_recall(default + wide_hall_maps(range(300, 302)), held_default, np.random.default_rng(0))
    assert hall > 0.8 and acc > 0.6, (hall, acc)
