"""Generated texture images whose classes differ in texture statistics (for the camera classifier tests)."""

from __future__ import annotations

import numpy as np
from PIL import Image
from scipy import ndimage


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


def make_set(root, rng: np.random.Generator, per_class: int) -> None:
    for cls in ("room", "hallway", "open_area"):
        (root / cls).mkdir(parents=True)
        for i in range(per_class):
            Image.fromarray(texture(cls, rng)).save(root / cls / f"{i:03d}.png")
