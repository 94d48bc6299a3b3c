"""Fitting P(a | C) by EM; the train-semantics / train-camera commands; the mapper's use of the layer."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from mapping.cli import app
from mapping.config import SimulationConfig
from mapping.semantics import default_semantic_model, load_semantic_model
from mapping.semantics.fit_tables import fit_category_appearance
from mapping.simulation import generated_floor, simulate_tour


def test_em_recovers_category_appearance_through_the_confusion():
    model = default_semantic_model()
    rng = np.random.default_rng(3)
    conf = model.confusion_table("laser")
    true_rows = {"hallway": [0.05, 0.9, 0.05], "lab": [0.2, 0.05, 0.75]}
    samples = {}
    for cat, row in true_rows.items():
        ev = []
        for _ in range(3000):
            a = rng.choice(3, p=row)
            l_ = rng.choice(3, p=conf[a])
            ev.append(conf @ np.eye(3)[l_])  # one-hot classifier output through P(l | a)
        samples[cat] = ev
    table, counts = fit_category_appearance(samples, model, pseudo=1.0)
    for cat, row in true_rows.items():
        got = [table[cat][a] for a in model.appearance_classes]
        np.testing.assert_allclose(got, row, atol=0.05)
        assert abs(sum(got) - 1) < 1e-9
    assert counts["office"] == 0 and table["office"] == model.category_appearance["office"]


@pytest.fixture(scope="module")
def small_tour(tmp_path_factory):
    cfg = SimulationConfig(tour_rooms=3, revisit_fraction=0.0, max_tour_length=80.0)
    tour = simulate_tour(generated_floor(seed=5), config=cfg, rng=np.random.default_rng(5))
    return tour.write(tmp_path_factory.mktemp("tour") / "t")


def test_train_semantics_cli_writes_a_valid_fitted_model(small_tour, tmp_path):
    out = tmp_path / "model.json"
    res = CliRunner().invoke(app, ["train-semantics", str(small_tour), "--out", str(out)])
    assert res.exit_code == 0, res.output
    m = load_semantic_model(out)
    assert m.category_names == default_semantic_model().category_names
    assert m.provenance["samples"]["hallway"] > 0
    # The simulated hallway always looks like a hallway to its (80 %) classifier: the fitted row says so.
    assert max(m.category_appearance["hallway"], key=m.category_appearance["hallway"].get) == "hallway"
    assert json.loads(out.read_text())["categories"]["hallway"] == default_semantic_model().categories["hallway"]


def test_train_camera_cli_rejects_an_empty_folder(tmp_path):
    res = CliRunner().invoke(app, ["train-camera", str(tmp_path)])
    assert res.exit_code == 1
    assert f"{tmp_path}: no images: expected DIR/<class>/*.png|*.jpg" in res.output


@pytest.mark.realdata
@pytest.mark.slow
def test_train_laser_cli_writes_model_report_and_confusion(shared_data, tmp_path):
    model = tmp_path / "model.json"
    data = json.loads(default_semantic_model().to_json())
    data.pop("vocabulary")
    data["categories"] = default_semantic_model().categories
    model.write_text(json.dumps(data))
    out, report = tmp_path / "laser.json", tmp_path / "report.json"
    res = CliRunner().invoke(app, ["train-laser", "--data", str(shared_data), "--out", str(out), "--scans", "10",
                                   "--report", str(report), "--update-model", str(model)])
    assert res.exit_code == 0, res.output
    rep = json.loads(report.read_text())
    assert rep["test_scans"] == 100 and len(rep["test_maps"]) == 10
    counts = np.array(rep["confusion_counts"])
    assert counts.sum() == 100
    fitted = load_semantic_model(model)
    table = fitted.confusion_table("laser")
    np.testing.assert_allclose(table.sum(axis=1), 1.0, atol=1e-9)
    rows = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1)
    np.testing.assert_allclose(table[counts.sum(axis=1) > 0], rows[counts.sum(axis=1) > 0], atol=2e-4)
