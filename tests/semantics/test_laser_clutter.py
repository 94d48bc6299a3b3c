"""The laser classifier on cluttered scans: beam-spacing invariance, the envelope, the scan augmentation."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from mapping.cli import app
from mapping.config import SimulationConfig
from mapping.errors import InputError
from mapping.semantics.builtin import default_laser_classifier
from mapping.semantics.laser_data import CLASSES, ScanAugmentation, from_floor, sample_scans
from mapping.semantics.laser_features import FEATURE_NAMES, batch_features, scan_features, select_features
from mapping.semantics.laser_real import read_registration
from mapping.semantics.laser_training import furnished_held_out, labelled_scans, room_vs_hallway
from mapping.semantics.scene_classifier import fit_linear_classifier
from mapping.simulation.generated_floor import generated_floor

CFG = SimulationConfig()
#: Measured: exact-only 56.5 %, exact + roughened 69.5 % (all features).
MARGIN = 0.08


def test_a_half_degree_scan_has_the_features_of_its_one_degree_subset():
    rng = np.random.default_rng(3)
    fine = np.linspace(-np.pi / 2, np.pi / 2, 361)
    r = 2.0 + rng.random(361) * 3.0
    r[rng.random(361) < 0.05] = np.inf
    np.testing.assert_allclose(scan_features(r, fine, range_max=30.0), scan_features(r[::2], fine[::2], range_max=30.0))


def test_envelope_sees_the_walls_behind_clutter():
    a = np.linspace(-np.pi / 2, np.pi / 2, 181)
    walls = np.full(181, 4.0)
    cluttered = walls.copy()
    cluttered[::9] = 0.8  # a chair leg every 9°, narrower than the envelope window
    i = FEATURE_NAMES.index
    fw, fc = scan_features(walls, a, range_max=30.0), scan_features(cluttered, a, range_max=30.0)
    assert fc[i("env_mean")] == pytest.approx(fw[i("env_mean")])
    assert fc[i("min_range")] < fw[i("min_range")]
    assert fc[i("clutter_fraction")] > 0.1 and fw[i("clutter_fraction")] == 0.0


def test_select_features_picks_a_models_columns_by_name():
    f = np.arange(len(FEATURE_NAMES), dtype=float)
    assert select_features(f, ["std_range", "openings"]).tolist() == [1.0, float(len(FEATURE_NAMES) - 1)]


def test_augmented_scans_have_clutter_and_no_return_runs():
    lmap = from_floor(generated_floor(seed=7))
    r0, _, _ = sample_scans(lmap, count=100, config=CFG, rng=np.random.default_rng(0))
    r1, _, lab = sample_scans(lmap, count=100, config=CFG, rng=np.random.default_rng(0),
                              augment=ScanAugmentation(glass_probability=1.0))
    assert r1.shape == r0.shape and len(lab) == 100
    assert np.mean(~np.isfinite(r1)) > np.mean(~np.isfinite(r0)) + 0.02
    # Exact scans are unchanged by the option's existence (same generator, no augmentation).
    r2, _, _ = sample_scans(lmap, count=100, config=CFG, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(r0, r2)


def test_the_intel_log_is_refused_for_training(tmp_path):
    p = tmp_path / "reg.json"
    row = {"plan": "lab_intel", "transform": {"theta": 0, "tx": 0, "ty": 0, "resolution": 0.05}}
    p.write_text(json.dumps({"results": [{"log": "intel", **row}, {"log": "freiburg-079", **row}]}))
    with pytest.raises(InputError, match=r"reg\.json: log: intel: kept as an independent check"):
        read_registration(p)
    assert [t.log for t in read_registration(p, ["freiburg-079"])] == ["freiburg-079"]
    with pytest.raises(InputError, match=r"log: freiburg-101: not in the registration file"):
        read_registration(p, ["freiburg-101"])


def test_training_on_roughened_scans_holds_up_on_cluttered_scans_of_another_floor():
    """Trained on two generated floors, scored on cluttered scans of a third: adding the roughened scans to the
    exact ones (the ``--augment`` recipe) must beat the exact-only recipe by a clear margin."""
    rng = np.random.default_rng(0)
    train = [from_floor(generated_floor(seed=s)) for s in (1, 2)]
    x, y, _ = labelled_scans(train, per_map=150, config=CFG, rng=rng)
    xa, ya, _ = labelled_scans(train, per_map=150, config=CFG, rng=rng, augment=ScanAugmentation())
    xt, yt, _ = labelled_scans([from_floor(generated_floor(seed=3))], per_map=200, config=CFG, rng=rng,
                               augment=ScanAugmentation())

    def accuracy(xs: np.ndarray, ys: list[str]) -> float:
        clf = fit_linear_classifier(xs, ys, kind="laser", classes=list(CLASSES), feature_names=list(FEATURE_NAMES))
        return float(np.mean([a == b for a, b in zip(clf.predict(xt), yt)]))

    exact, rough = accuracy(x, y), accuracy(np.vstack([x, xa]), y + ya)
    assert rough >= exact + MARGIN, (exact, rough)


def test_train_laser_real_logs_need_a_registration(tmp_path):
    res = CliRunner().invoke(app, ["train-laser", "--data", str(tmp_path), "--real-logs", "freiburg-079"])
    assert res.exit_code == 1
    assert "--real-logs: needs --real-registration" in res.output


@pytest.mark.realdata
@pytest.mark.xfail(strict=True, reason="the shipped model is trained on empty plans (63.3 % / 70.3 % here); the "
                   "furnished + roughened candidate passes (77.0 % / 84.3 %) but is not shipped: worse on "
                   "freiburg-101 and on the exact held-out maps (benchmarks/results/radish_laser_classifier.md)")
def test_shipped_model_on_furnished_cluttered_held_out_scans(shared_data):
    """Held-out ipa maps with their furniture drawn and roughened scans (clutter, no-return runs, robot-like
    poses). A shipped model that passes turns this strict xfail into a failure: then drop the mark."""
    clf = default_laser_classifier()
    rng = np.random.default_rng(2024)
    truth, pred = [], []
    for lmap in furnished_held_out(shared_data, ("Freiburg79_scan", "office_b", "lab_f_scan", "office_d")):
        r, angles, labels = sample_scans(lmap, count=150, config=CFG, rng=rng, augment=ScanAugmentation())
        truth += labels
        pred += clf.predict(select_features(batch_features(r, angles, range_max=CFG.range_max), clf.feature_names))
    assert float(np.mean([a == b for a, b in zip(truth, pred)])) >= 0.70
    assert room_vs_hallway(truth, pred) >= 0.78
