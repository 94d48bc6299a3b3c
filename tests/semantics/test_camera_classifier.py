"""CRFH-like camera classifier on a generated image set whose classes differ in texture statistics."""

from __future__ import annotations

import numpy as np
from PIL import Image
from semantics_helpers import make_set, texture

from mapping.config import ParticleConfig, SemanticsConfig, SemmapConfig
from mapping.events import ImageEvent, OdometryEvent, ScanEvent
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantics.crfh import classify_image, train_camera


def test_camera_classifier_separates_texture_classes(tmp_path):
    rng = np.random.default_rng(7)
    make_set(tmp_path / "train", rng, 15)
    make_set(tmp_path / "test", rng, 10)
    model = train_camera(tmp_path / "train")
    assert model.classes == ["hallway", "open_area", "room"]
    hits = 0
    total = 0
    for cls in ("room", "hallway", "open_area"):
        for f in sorted((tmp_path / "test" / cls).iterdir()):
            probs = classify_image(model, f)
            assert abs(sum(probs.values()) - 1) < 1e-9
            hits += max(probs, key=probs.get) == cls
            total += 1
    assert hits / total >= 0.9
    # Round trip through the JSON file keeps predictions.
    p = model.save(tmp_path / "camera.json")
    from mapping.semantics.scene_classifier import load_classifier

    again = load_classifier(p)
    f = next((tmp_path / "test" / "room").iterdir())
    assert classify_image(again, f) == classify_image(model, f)


def _corridor_events(tour_dir, n_images):
    """A 6 m straight drive in an open space with one image event per metre (files under tour_dir/images)."""
    angles = np.linspace(-np.pi / 2, np.pi / 2, 91)
    sin = np.maximum(np.abs(np.sin(angles)), 1e-9)
    ranges = np.minimum(1.0 / sin, 20.0)  # walls 1 m to either side, open ahead
    events = []
    for k in range(31):
        t = 0.2 * k
        events.append(OdometryEvent(t=t, x=0.2 * k, y=0.0, theta=0.0))
        events.append(ScanEvent(t=t, angle_min=-np.pi / 2, angle_increment=float(angles[1] - angles[0]),
                                range_min=0.05, range_max=30.0, ranges=ranges))
        if k % 5 == 2 and k // 5 < n_images:
            events.append(ImageEvent(t=t, file=f"images/{k:03d}.png", where=f"{tour_dir / 'tour.jsonl'}:{k + 1}"))
    return events


def test_mapper_classifies_image_events_with_a_loaded_camera_model(tmp_path):
    rng = np.random.default_rng(11)
    make_set(tmp_path / "train", rng, 12)
    model_path = train_camera(tmp_path / "train").save(tmp_path / "camera.json")
    tour = tmp_path / "tour"
    (tour / "images").mkdir(parents=True)
    for k in range(31):
        Image.fromarray(texture("hallway", rng)).save(tour / "images" / f"{k:03d}.png")
    events = _corridor_events(tour, n_images=6)

    def run(**sem):
        cfg = SemmapConfig(particles=ParticleConfig(count=1), semantics=SemanticsConfig(laser_classifier=None, **sem))
        return SemanticGraphMapper(cfg).run(events).particles[0]

    with_camera = run(camera_classifier=str(model_path))
    without = run(camera_classifier=None)
    r = with_camera.topology.region_of[0]
    hall = with_camera.semantics.categories.index("hallway")
    assert with_camera.semantics.category_distribution(r)[hall] > 0.5
    np.testing.assert_allclose(without.semantics.category_distribution(without.topology.region_of[0]),
                               without.semantics.model.prior, atol=1e-12)


def test_train_camera_cli_measures_held_out_confusion_into_the_model(tmp_path):
    import json

    from typer.testing import CliRunner

    from mapping.cli import app
    from mapping.semantics import default_semantic_model, load_semantic_model

    make_set(tmp_path / "imgs", np.random.default_rng(5), 12)
    model = tmp_path / "model.json"
    data = json.loads(default_semantic_model().to_json())
    data.pop("vocabulary")
    data["categories"] = default_semantic_model().categories
    model.write_text(json.dumps(data))
    out = tmp_path / "camera.json"
    res = CliRunner().invoke(app, ["train-camera", str(tmp_path / "imgs"), "--out", str(out), "--holdout", "0.25",
                                   "--update-model", str(model)])
    assert res.exit_code == 0, res.output
    assert "27 training images" in res.output and "held-out (9 images)" in res.output
    conf = load_semantic_model(model).confusion_table("camera")
    np.testing.assert_allclose(conf.sum(axis=1), 1.0, atol=1e-9)
    assert np.trace(conf) / 3 >= 0.6  # textures separate well; 3 test images per class
    assert load_semantic_model(model).provenance["confusion.camera"].startswith("held-out 9 images")
