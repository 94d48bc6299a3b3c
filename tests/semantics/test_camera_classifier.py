"""CRFH-like camera classifier on a generated image set whose classes differ in texture statistics."""

from __future__ import annotations

import numpy as np
from PIL import Image
from scipy import ndimage

from mapping.semantics.crfh import classify_image, train_camera


def texture(cls: str, rng: np.random.Generator, size: int = 72) -> np.ndarray:
    """hallway: oriented stripes (long vertical edges); room: smooth blobs; open_area: fine isotropic grain."""
    noise = rng.standard_normal((size, size))
    if cls == "hallway":
        period = rng.uniform(6, 12)
        x = np.arange(size)[None, :] + rng.uniform(0, period)
        img = np.sin(2 * np.pi * x / period) + 0.6 * ndimage.gaussian_filter(noise, 1.0)
    elif cls == "room":
        img = ndimage.gaussian_filter(noise, rng.uniform(4, 6))
        img /= img.std()
    else:
        img = ndimage.gaussian_filter(noise, 0.7)
        img /= img.std()
    img = (img - img.min()) / (np.ptp(img) + 1e-9) * rng.uniform(0.6, 1.0) + rng.uniform(0, 0.2)
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)


def make_set(root, rng, per_class):
    for cls in ("room", "hallway", "open_area"):
        (root / cls).mkdir(parents=True)
        for i in range(per_class):
            Image.fromarray(texture(cls, rng)).save(root / cls / f"{i:03d}.png")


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
