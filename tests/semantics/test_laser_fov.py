"""The built-in laser classifier per field of view: model selection by a scan's angular extent, the wider models."""

from __future__ import annotations

import hashlib
import math
from importlib import resources

import numpy as np
import pytest
from typer.testing import CliRunner

from mapping.cli import app
from mapping.config import SemanticsConfig, SimulationConfig
from mapping.events import ScanEvent
from mapping.filter.nodes import Node
from mapping.semantics.builtin import (
    LASER_MODELS,
    SceneClassifiers,
    builtin_laser_classifier,
    default_laser_classifier,
    laser_model_for,
    nearest_fov,
    scan_fov_deg,
)
from mapping.semantics.laser_data import CLASSES, HELD_OUT_MAPS, from_floor, sample_scans
from mapping.semantics.laser_features import model_features
from mapping.semantics.laser_training import fov_laser, room_vs_hallway
from mapping.semantics.scene_classifier import load_classifier
from mapping.simulation.generated_floor import generated_floor

#: Three-class accuracy a wider model must reach on a held-out generated floor (the 180° model's held-out figure is
#: 73.5 % on the ipa maps, docs/models/laser-classifier.md).
ACCURACY_BOUND = 0.6
#: sha256 of the shipped 180° model: it is not retrained (docs/models/laser-classifier.md, "Reproduce").
SHIPPED_180_SHA256 = "8c8a8880895608b4c75d6e475cd4f6ea99dab4ea53a4b37bb55b95e1a20f01b2"


def _scan(fov_deg: float, beams: int, ranges: np.ndarray | None = None) -> ScanEvent:
    inc = math.radians(fov_deg) / (beams - 1)
    r = np.full(beams, 3.0) if ranges is None else ranges
    return ScanEvent(t=0.0, angle_min=-math.radians(fov_deg) / 2, angle_increment=inc, range_min=0.05,
                     range_max=30.0, ranges=r)


def _node(scan: ScanEvent) -> Node:
    return Node(id=0, t=0.0, odom=np.zeros(3), points=scan.points(), scan=scan)


@pytest.mark.parametrize(("fov", "beams", "extent"), [(180.0, 181, 180.0), (360.0, 361, 360.0), (270.0, 1081, 270.0),
                                                      (180.0, 361, 180.0)])
def test_scan_extent_is_first_to_last_beam(fov, beams, extent):
    s = _scan(fov, beams)
    assert scan_fov_deg(s.angle_increment, s.n_beams) == pytest.approx(extent)


@pytest.mark.parametrize(("fov", "model"), [(180.0, 180.0), (360.0, 360.0), (270.0, 270.0), (359.0, 360.0),
                                            (240.0, 270.0), (200.0, 180.0), (90.0, 180.0), (225.0, 180.0),
                                            (315.0, 270.0), (330.0, 360.0)])
def test_nearest_trained_field_of_view(fov, model):
    assert nearest_fov(fov) == model
    assert laser_model_for(fov).meta["laser"]["fov_deg"] == model


def test_every_listed_model_loads_with_its_field_of_view():
    for fov in LASER_MODELS:
        clf = builtin_laser_classifier(fov)
        assert clf.kind == "laser" and clf.classes == list(CLASSES)
        assert clf.meta["laser"]["fov_deg"] == fov and clf.meta["laser"]["beams"] == int(fov) + 1
        if fov != 180.0:
            assert f"--fov {fov:g}" in clf.meta["command"]
            assert not set(clf.meta["trained_on"]) & set(HELD_OUT_MAPS)


def test_shipped_180_model_is_unchanged():
    data = resources.files("mapping").joinpath(LASER_MODELS[180.0].model).read_bytes()
    assert hashlib.sha256(data).hexdigest() == SHIPPED_180_SHA256
    assert default_laser_classifier() is builtin_laser_classifier(180.0)


@pytest.mark.parametrize(("fov", "beams", "model"), [(360.0, 361, 360.0), (180.0, 181, 180.0), (180.0, 361, 180.0),
                                                     (250.0, 251, 270.0)])
def test_mapper_runs_the_model_of_the_scans_field_of_view(fov, beams, model):
    rng = np.random.default_rng(0)
    scan = _scan(fov, beams, 2.0 + 3.0 * rng.random(beams))
    scene = SceneClassifiers.from_config(SemanticsConfig())
    clf = builtin_laser_classifier(model)
    want = clf.probs_dict(model_features(scan.ranges, scan.angles(), range_max=scan.range_max,
                                         names=clf.feature_names))
    assert scene.laser(_node(scan)).probs == want


def test_a_configured_model_file_serves_every_field_of_view(tmp_path):
    path = builtin_laser_classifier(180.0).save(tmp_path / "mine.json")
    scene = SceneClassifiers.from_config(SemanticsConfig(laser_classifier=str(path)))
    scan = _scan(360.0, 361, np.linspace(1.0, 6.0, 361))
    clf = default_laser_classifier()
    want = clf.probs_dict(model_features(scan.ranges, scan.angles(), range_max=30.0, names=clf.feature_names))
    assert scene.laser(_node(scan)).probs == want
    assert SceneClassifiers.from_config(SemanticsConfig(laser_classifier=None)).laser(_node(scan)) is None


@pytest.mark.parametrize("fov", [360.0, 270.0])
def test_wider_model_on_a_held_out_generated_floor(fov):
    """Scans of a generated floor none of the models trained on (training floors: seeds 100-105)."""
    cfg = fov_laser(SimulationConfig(), fov)
    r, angles, truth = sample_scans(from_floor(generated_floor(seed=3)), count=200, config=cfg,
                                    rng=np.random.default_rng(7))
    clf = laser_model_for(fov)
    x = np.stack([model_features(s, angles, range_max=cfg.range_max, names=clf.feature_names) for s in r])
    pred = clf.predict(x)
    shipped = default_laser_classifier()
    xs = np.stack([model_features(s, angles, range_max=cfg.range_max, names=shipped.feature_names) for s in r])
    old = shipped.predict(xs)
    acc, acc_old = np.mean([a == b for a, b in zip(truth, pred)]), np.mean([a == b for a, b in zip(truth, old)])
    assert acc >= ACCURACY_BOUND, (acc, acc_old)
    assert room_vs_hallway(truth, pred) >= 0.85
    assert acc > acc_old + 0.1  # the 180° model on the whole wide scan is what it replaces



def test_360_model_calls_a_360_room_scan_a_room():
    """A 4 m × 5 m room and a 2 m × 24 m corridor, seen all round from their centres."""
    angles = np.linspace(-math.pi, math.pi, 361)
    c, s = np.abs(np.cos(angles)), np.abs(np.sin(angles))

    def box(half_w: float, half_l: float) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return np.minimum(np.where(c > 1e-12, half_l / c, np.inf), np.where(s > 1e-12, half_w / s, np.inf))
    clf = laser_model_for(360.0)
    room = clf.probs_dict(model_features(box(2.0, 2.5), angles, range_max=30.0, names=clf.feature_names))
    hall = clf.probs_dict(model_features(box(1.0, 12.0), angles, range_max=30.0, names=clf.feature_names))
    assert max(room, key=room.__getitem__) == "room"
    assert max(hall, key=hall.__getitem__) == "hallway"


@pytest.mark.realdata
@pytest.mark.slow
def test_train_laser_fov_trains_on_that_laser(shared_data, tmp_path):
    out = tmp_path / "laser360.json"
    res = CliRunner().invoke(app, ["train-laser", "--data", str(shared_data), "--out", str(out), "--scans", "10",
                                   "--fov", "360"])
    assert res.exit_code == 0, res.output
    clf = load_classifier(out)
    assert clf.meta["laser"]["fov_deg"] == 360.0 and clf.meta["laser"]["beams"] == 361
    assert clf.meta["command"] == f"semmap train-laser --data {shared_data} --scans 10 --seed 0 --fov 360"
    assert not set(clf.meta["trained_on"]) & set(HELD_OUT_MAPS)
