"""The shipped camera model (mapping/data/camera_classifier.json) on buildings it was not trained on."""

from __future__ import annotations

import numpy as np
from PIL import Image

from mapping.semantics.builtin import default_camera_classifier
from mapping.semantics.camera_data import render_frames
from mapping.semantics.crfh import classify_image
from mapping.simulation.generated_floor import generated_floor


def test_shipped_camera_model_generalises_to_generated_floors(tmp_path):
    """Trained on ten ipa buildings only; generated floors have other geometry and their own looks (measured 0.64
    three-class accuracy on floors 1-3, chance 0.33; hallway frames 0.9)."""
    model = default_camera_classifier()
    assert model.kind == "camera" and model.classes == ["hallway", "open_area", "room"]
    hits = hall_hits = halls = 0
    frames = [f for seed in (1, 2, 3) for f in render_frames(generated_floor(seed=seed), count=40,
                                                             rng=np.random.default_rng(seed))]
    for k, (frame, cls) in enumerate(frames):
        Image.fromarray(frame).save(tmp_path / f"{k}.png")
        probs = classify_image(model, tmp_path / f"{k}.png")
        top = max(probs, key=probs.get)
        hits += top == cls
        if cls == "hallway":
            halls += 1
            hall_hits += top == "hallway"
    assert hits / len(frames) >= 0.5
    assert halls and hall_hits / halls >= 0.7


def test_shipped_camera_model_is_small_and_says_how_it_was_made():
    from importlib import resources

    text = resources.files("mapping").joinpath("data/camera_classifier.json").read_text()
    assert len(text) < 2_000_000
    meta = default_camera_classifier().meta
    assert meta["command"].startswith("semmap train-camera camset --holdout-buildings Freiburg79_scan,")
