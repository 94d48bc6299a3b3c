"""Each shipped laser model's own confusion table P(l | a): shipped beside the model, read by the factor graph for
the outputs of that model (docs/models/laser-classifier.md, "Confusion tables")."""

from __future__ import annotations

import json
import math
from importlib import resources

import numpy as np
import pytest
from typer.testing import CliRunner

from benchmarks.mapping.varied_tours import BUILDINGS
from mapping.cli import app
from mapping.config import ParticleConfig, SemanticsConfig, SemmapConfig, SimulationConfig
from mapping.errors import InputError
from mapping.events import ScanEvent
from mapping.filter.nodes import Node
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantics import FactorGraphSemantics
from mapping.semantics.builtin import LASER_MODELS, SceneClassifiers, builtin_laser_model, laser_model_for
from mapping.semantics.laser_confusion import LaserConfusion, confusion_from_counts, load_laser_confusion
from mapping.semantics.laser_data import HELD_OUT_MAPS, TABLE_MAPS
from mapping.semantics.laser_features import model_features
from mapping.semantics.model import default_semantic_model
from mapping.simulation import generated_floor, simulate_tour

WIDE = [f for f in LASER_MODELS if f != 180.0]


def _shipped_table(fov: float) -> dict:
    """The table file of the ``fov`` model read as plain JSON (not through the code under test)."""
    path = resources.files("mapping").joinpath(f"data/laser_confusion_fov{fov:g}.json")
    return json.loads(path.read_text())


def _array(table: dict, classes: tuple[str, ...]) -> np.ndarray:
    return np.array([[table[a][b] for b in classes] for a in classes])


def _scan(fov_deg: float, beams: int, ranges: np.ndarray) -> ScanEvent:
    return ScanEvent(t=0.0, angle_min=-math.radians(fov_deg) / 2, angle_increment=math.radians(fov_deg) / (beams - 1),
                     range_min=0.05, range_max=30.0, ranges=ranges)


def test_table_maps_are_held_out_and_never_scored_by_the_varied_test_bed():
    assert set(TABLE_MAPS) <= set(HELD_OUT_MAPS)
    assert not set(TABLE_MAPS) & set(BUILDINGS)


@pytest.mark.parametrize("fov", WIDE)
def test_every_wider_model_ships_its_own_table_made_by_the_training_command(fov):
    raw = _shipped_table(fov)
    table = LaserConfusion.model_validate(raw)
    clf = builtin_laser_model(fov).classifier
    assert table.classes == clf.classes
    assert table.test_maps == list(TABLE_MAPS) and not set(table.test_maps) & set(clf.meta["trained_on"])
    assert table.test_scans == sum(map(sum, table.confusion_counts))
    assert table.confusion == confusion_from_counts(table.confusion_counts, table.classes)
    assert table.command == (f"semmap train-laser --data ../shared/data --scans 300 --seed 0 --fov {fov:g} --measure "
                             f"mapping/data/laser_classifier_fov{fov:g}.json --confusion-out "
                             f"mapping/data/laser_confusion_fov{fov:g}.json")
    assert builtin_laser_model(fov).confusion == raw["confusion"]


def test_the_180_model_keeps_the_semantic_models_table():
    assert LASER_MODELS[180.0].confusion is None and builtin_laser_model(180.0).confusion is None
    scan = _scan(180.0, 181, np.linspace(1.0, 5.0, 181))
    node = Node(id=0, t=0.0, odom=np.zeros(3), points=scan.points(), scan=scan)
    assert SceneClassifiers.from_config(SemanticsConfig(laser_model_confusion=True)).laser(node).confusion is None


@pytest.mark.parametrize("fov", WIDE)
def test_a_wide_scan_carries_its_models_table_only_when_asked(fov):
    beams = int(fov) + 1
    scan = _scan(fov, beams, np.linspace(1.0, 5.0, beams))
    node = Node(id=0, t=0.0, odom=np.zeros(3), points=scan.points(), scan=scan)
    on = SceneClassifiers.from_config(SemanticsConfig(laser_model_confusion=True)).laser(node)
    off = SceneClassifiers.from_config(SemanticsConfig()).laser(node)
    assert on.confusion == _shipped_table(fov)["confusion"] and off.confusion is None
    assert on.probs == off.probs


def test_a_configured_model_file_uses_the_semantic_models_table(tmp_path):
    path = laser_model_for(360.0).save(tmp_path / "mine360.json")
    scan = _scan(360.0, 361, np.linspace(1.0, 5.0, 361))
    node = Node(id=0, t=0.0, odom=np.zeros(3), points=scan.points(), scan=scan)
    out = SceneClassifiers.from_config(SemanticsConfig(laser_classifier=str(path), laser_model_confusion=True)).laser(node)
    assert out.confusion is None


@pytest.fixture(scope="module")
def tour360():
    sim = SimulationConfig(fov_deg=360.0, beams=361, appearance_rate_hz=0.0, tour_rooms=2, revisit_fraction=0.0,
                           max_tour_length=20.0)
    tour = simulate_tour(generated_floor(seed=8), config=sim, rng=np.random.default_rng(8))
    return [e for e in tour.events if e.type not in ("utterance", "appearance")]


@pytest.mark.parametrize("own_table", [True, False])
def test_factor_graph_reads_the_360_models_table_on_a_360_tour(tour360, own_table):
    """With ``laser_model_confusion`` the evidence of every node of a 360° tour is Σ_l P_360(l | a) q(l), not the
    semantic model's 180° table; without it (the default), the semantic model's."""
    cfg = SemmapConfig(particles=ParticleConfig(count=2), semantics=SemanticsConfig(laser_model_confusion=own_table))
    mapper = SemanticGraphMapper(cfg).run(tour360)
    layer = mapper.particles[0].semantics
    assert isinstance(layer, FactorGraphSemantics)
    classes = layer.appearance_classes
    own = _array(_shipped_table(360.0)["confusion"], classes)
    old = default_semantic_model().confusion_table("laser")
    want, other = (own, old) if own_table else (old, own)
    clf = laser_model_for(360.0)
    assert len(mapper.nodes) >= 3
    for node in mapper.nodes:
        s = node.scan
        probs = clf.probs_dict(model_features(s.ranges, s.angles(), range_max=s.range_max, names=clf.feature_names))
        q = np.array([probs[c] for c in classes])
        np.testing.assert_allclose(layer.node_evidence(node.id), np.log(want @ q), rtol=0, atol=1e-12)
        assert not np.allclose(layer.node_evidence(node.id), np.log(other @ q), rtol=0, atol=1e-6)


def test_observe_builtin_with_a_table_uses_it_and_other_outputs_keep_the_models():
    sem = FactorGraphSemantics(default_semantic_model())
    for n in (0, 1):
        sem.add_node(n, 0)
    q = {"room": 0.6, "hallway": 0.3, "open_area": 0.1}
    own = {"room": {"room": 0.9, "hallway": 0.05, "open_area": 0.05},
           "hallway": {"room": 0.1, "hallway": 0.8, "open_area": 0.1},
           "open_area": {"room": 0.2, "hallway": 0.1, "open_area": 0.7}}
    sem.observe_builtin(0, "laser", q, confusion=own)
    sem.observe_builtin(1, "laser", q)
    classes = sem.appearance_classes
    qv = np.array([q[c] for c in classes])
    np.testing.assert_allclose(sem.node_evidence(0), np.log(_array(own, classes) @ qv), atol=1e-12)
    np.testing.assert_allclose(sem.node_evidence(1), np.log(sem.model.confusion_table("laser") @ qv), atol=1e-12)


def test_a_table_without_a_class_of_the_layer_is_an_error_naming_it():
    sem = FactorGraphSemantics(default_semantic_model())
    sem.add_node(0, 0)
    two = {"room": {"room": 1.0, "hallway": 0.0}, "hallway": {"room": 0.0, "hallway": 1.0}}
    with pytest.raises(ValueError, match="confusion: no entry for appearance class 'open_area'"):
        sem.observe_builtin(0, "laser", {"room": 1.0}, confusion=two)


def test_a_bad_table_file_is_an_error_naming_the_file_and_field():
    raw = _shipped_table(360.0)
    raw["confusion"]["room"]["room"] = -0.1
    with pytest.raises(InputError) as err:
        load_laser_confusion(json.dumps(raw), "mapping/data/laser_confusion_fov360.json")
    assert str(err.value) == ("mapping/data/laser_confusion_fov360.json: confusion.room.room: must be a finite "
                              "probability >= 0, got -0.1")
    with pytest.raises(InputError, match=r"^t\.json: test_scans: Input should be greater than or equal to 1$"):
        load_laser_confusion(json.dumps({**_shipped_table(360.0), "test_scans": 0}), "t.json")


def test_rounded_rows_sum_to_one():
    table = confusion_from_counts([[1, 1, 1], [0, 2, 1], [0, 0, 0]], ["room", "hallway", "open_area"])
    assert table["room"] == {"room": 0.3334, "hallway": 0.3333, "open_area": 0.3333}
    assert table["open_area"] == {"room": 0.0, "hallway": 0.0, "open_area": 1.0}  # no scans: no confusion
    assert all(abs(sum(r.values()) - 1.0) < 1e-9 for r in table.values())


def test_measure_refuses_a_model_of_another_field_of_view(tmp_path):
    model = resources.files("mapping").joinpath(LASER_MODELS[360.0].model)
    res = CliRunner().invoke(app, ["train-laser", "--data", str(tmp_path), "--measure", str(model), "--fov", "270",
                                   "--confusion-out", str(tmp_path / "t.json")])
    assert res.exit_code == 1
    assert f"--measure: {model} was trained on a 360° laser, --fov is 270" in res.output
    assert not (tmp_path / "t.json").exists()


@pytest.mark.realdata
@pytest.mark.slow
def test_measure_writes_the_shipped_models_table(shared_data, tmp_path):
    model = resources.files("mapping").joinpath(LASER_MODELS[360.0].model)
    conf = tmp_path / "confusion360.json"
    res = CliRunner().invoke(app, ["train-laser", "--data", str(shared_data), "--scans", "10", "--fov", "360",
                                   "--measure", str(model), "--confusion-out", str(conf)])
    assert res.exit_code == 0, res.output
    table = load_laser_confusion(conf.read_text(), conf)
    assert table.test_maps == list(TABLE_MAPS) and table.test_scans == 10 * len(TABLE_MAPS)
    assert table.command == (f"semmap train-laser --data {shared_data} --scans 10 --seed 0 --fov 360 "
                             f"--measure {model} --confusion-out {conf}")


@pytest.mark.realdata
@pytest.mark.slow
def test_train_laser_confusion_out_writes_the_table_of_the_table_maps(shared_data, tmp_path):
    out, conf = tmp_path / "laser270.json", tmp_path / "confusion270.json"
    res = CliRunner().invoke(app, ["train-laser", "--data", str(shared_data), "--out", str(out), "--scans", "10",
                                   "--fov", "270", "--confusion-out", str(conf)])
    assert res.exit_code == 0, res.output
    table = load_laser_confusion(conf.read_text(), conf)
    assert table.test_maps == list(TABLE_MAPS) and table.test_scans == 10 * len(TABLE_MAPS)
    assert table.command == (f"semmap train-laser --data {shared_data} --scans 10 --seed 0 --fov 270 "
                             f"--confusion-out {conf}")


def test_held_out_180_table_is_measured_on_no_scored_building_and_replaces_the_models_when_asked():
    """``semantics.laser_confusion_held_out``: the semantic model's confusion.laser (measured on every held-out map,
    the varied bed's six among them) is replaced by the 180° model's table on TABLE_MAPS; off, the shipped one."""
    raw = _shipped_table(180.0)
    table = LaserConfusion.model_validate(raw)
    assert table.test_maps == list(TABLE_MAPS) and not set(table.test_maps) & set(BUILDINGS)
    assert table.test_scans == sum(map(sum, table.confusion_counts))
    assert table.confusion == confusion_from_counts(table.confusion_counts, table.classes)
    assert table.command == ("semmap train-laser --data ../shared/data --scans 300 --seed 0 --measure "
                             "mapping/data/laser_classifier.json --confusion-out mapping/data/laser_confusion_fov180.json")
    from mapping.semantics.builtin import semantic_layer_factory

    held = semantic_layer_factory(SemanticsConfig(laser_confusion_held_out=True))()
    shipped = semantic_layer_factory(SemanticsConfig())()
    classes = held.appearance_classes
    np.testing.assert_allclose(held.model.confusion_table("laser"), _array(raw["confusion"], classes), atol=0)
    np.testing.assert_allclose(shipped.model.confusion_table("laser"),
                               default_semantic_model().confusion_table("laser"), atol=0)
    assert not np.allclose(held.model.confusion_table("laser"), shipped.model.confusion_table("laser"), atol=1e-3)
    # every other table is the shipped model's
    assert held.model.category_appearance == shipped.model.category_appearance
    np.testing.assert_allclose(held.model.confusion_table("camera"), shipped.model.confusion_table("camera"), atol=0)
