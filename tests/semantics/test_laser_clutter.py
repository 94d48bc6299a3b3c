"""The laser classifier on cluttered scans: beam-spacing invariance, the scan augmentation, the shipped model."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from mapping.cli import app
from mapping.config import SimulationConfig
from mapping.errors import InputError
from mapping.semantics.builtin import default_laser_classifier
from mapping.semantics.laser_data import ScanAugmentation, from_floor, sample_scans
from mapping.semantics.laser_features import FEATURE_NAMES, batch_features, scan_features, select_features
from mapping.semantics.laser_real import read_registration
from mapping.semantics.laser_training import furnished_held_out, room_vs_hallway
from mapping.simulation.generated_floor import generated_floor

CFG = SimulationConfig()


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


@pytest.mark.realdata
def test_shipped_model_on_furnished_cluttered_held_out_scans(shared_data):
    """Held-out ipa maps with their furniture drawn and roughened scans (clutter, no-return runs, robot-like
    poses): the model trained on empty plans only gets 59.6 % / 83.1 % room-vs-hallway here."""
    clf = default_laser_classifier()
    rng = np.random.default_rng(2024)
    truth, pred = [], []
    for lmap in furnished_held_out(shared_data, ("Freiburg79_scan", "office_b", "lab_f_scan", "office_d")):
        r, angles, labels = sample_scans(lmap, count=150, config=CFG, rng=rng, augment=ScanAugmentation())
        truth += labels
        pred += clf.predict(select_features(batch_features(r, angles, range_max=CFG.range_max), clf.feature_names))
    acc = float(np.mean([a == b for a, b in zip(truth, pred)]))
    assert acc >= 0.66, acc
    assert room_vs_hallway(truth, pred) >= 0.85


def test_train_laser_real_logs_need_a_registration(tmp_path):
    res = CliRunner().invoke(app, ["train-laser", "--data", str(tmp_path), "--real-logs", "freiburg-079"])
    assert res.exit_code == 1
    assert "--real-logs: needs --real-registration" in res.output
