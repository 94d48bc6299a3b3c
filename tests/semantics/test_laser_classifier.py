"""Laser scene classifier: features, training on generated floors, the shipped model on held-out ipa maps."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import SimulationConfig
from mapping.semantics.builtin import default_laser_classifier
from mapping.semantics.laser_data import HELD_OUT_MAPS, VORONOI_TRAINING, from_floor, sample_scans
from mapping.semantics.laser_features import FEATURE_NAMES, batch_features, scan_features, select_features
from mapping.semantics.laser_training import labelled_scans, room_vs_hallway
from mapping.semantics.scene_classifier import fit_linear_classifier
from mapping.simulation.generated_floor import generated_floor
from mapping.simulation.ipa_floor import ipa_floor

CFG = SimulationConfig()
ANGLES = np.linspace(-np.pi / 2, np.pi / 2, 181)


def _box_scan(half_width: float, half_length: float) -> np.ndarray:
    """Ranges from the centre of an axis-aligned rectangle, looking along +x (its length)."""
    c, s = np.cos(ANGLES), np.sin(ANGLES)
    with np.errstate(divide="ignore"):
        tx = np.where(np.abs(c) > 1e-12, half_length / np.abs(c), np.inf)
        ty = np.where(np.abs(s) > 1e-12, half_width / np.abs(s), np.inf)
    return np.minimum(tx, ty)


def test_features_are_finite_and_see_shape():
    corridor = scan_features(_box_scan(1.0, 12.0), ANGLES, range_max=30.0)
    room = scan_features(_box_scan(2.0, 2.5), ANGLES, range_max=30.0)
    assert corridor.shape == (len(FEATURE_NAMES),) and np.isfinite(corridor).all()
    i = FEATURE_NAMES.index
    assert corridor[i("side_width")] == pytest.approx(2.0, abs=0.01)
    assert room[i("side_width")] == pytest.approx(4.0, abs=0.01)
    assert corridor[i("axis_ratio")] < room[i("axis_ratio")]
    # Beams with no return count as far away and are counted.
    r = _box_scan(2.0, 2.5)
    r[:30] = np.inf
    f = scan_features(r, ANGLES, range_max=30.0)
    assert f[i("no_return_fraction")] == pytest.approx(30 / 181)


def test_classifier_trained_on_generated_floors_generalises_to_another():
    rng = np.random.default_rng(0)
    train = [from_floor(generated_floor(seed=s)) for s in (1, 2)]
    x, y, _ = labelled_scans(train, per_map=150, config=CFG, rng=rng)
    clf = fit_linear_classifier(x, y, kind="laser", classes=["room", "hallway", "open_area"],
                                feature_names=list(FEATURE_NAMES))
    xt, yt, _ = labelled_scans([from_floor(generated_floor(seed=3))], per_map=150, config=CFG, rng=rng)
    pred = clf.predict(xt)
    assert room_vs_hallway(yt, pred) >= 0.85
    assert np.mean([a == b for a, b in zip(yt, pred)]) >= 0.6


@pytest.mark.realdata
def test_shipped_model_on_held_out_ipa_scans(shared_data):
    """The shipped model (trained without these buildings) on fresh scans of three held-out maps."""
    clf = default_laser_classifier()
    assert not set(clf.meta["trained_on"]) & set(HELD_OUT_MAPS)
    assert len(clf.meta["trained_on"]) >= len(VORONOI_TRAINING)
    rng = np.random.default_rng(12345)
    truth, pred = [], []
    for name in ("Freiburg79_scan", "office_b", "lab_f_scan"):
        r, angles, labels = sample_scans(from_floor(ipa_floor(name, data_dir=shared_data)), count=150,
                                         config=CFG, rng=rng)
        truth += labels
        pred += clf.predict(select_features(batch_features(r, angles, range_max=CFG.range_max), clf.feature_names))
    assert room_vs_hallway(truth, pred) >= 0.85
