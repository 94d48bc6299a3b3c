"""Camera scene classifier: a CRFH-like descriptor and a linear classifier (ICRA 2014 §IV-C.1, ref [21]).

Composed Receptive Field Histograms (Linde & Lindeberg 2004; Pronobis et al. for place recognition)
histogram the joint values of several Gaussian-derivative filter responses. Here, at each scale σ in
``SCALES`` the scale-normalised responses (σ·L_x, σ·L_y, σ²·∇²L) of the grey image are squashed by
tanh (after dividing by a per-channel scale learnt on the training images) and binned jointly into
``BINS``³ cells; the per-scale histograms are concatenated and square-rooted (Hellinger map), and a
multinomial logistic regression (:mod:`scene_classifier`) maps them to appearance classes.

Deviation: CRFH uses sparse high-dimensional histograms with more filters (second-order L_xx, L_xy,
L_yy) and an SVM; this keeps a few hundred dense bins and a linear model. No indoor image model ships:
``semmap train-camera DIR`` trains one on the user's own labelled folders.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image
from scipy import ndimage

from mapping.errors import InputError
from mapping.semantics.scene_classifier import LinearSceneClassifier, fit_linear_classifier

FloatArray = NDArray[np.float64]
SCALES: tuple[float, ...] = (1.0, 2.0, 4.0)
BINS = 4
#: Images are resized so their longer side is this many pixels (speed; descriptors are scale-normalised).
MAX_SIDE = 160
IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg"}


def grey_image(path: str | Path) -> FloatArray:
    """Grey image in [0, 1], longer side at most :data:`MAX_SIDE`."""
    p = Path(path)
    try:
        with Image.open(p) as im:
            im = im.convert("L")
            s = MAX_SIDE / max(im.size)
            if s < 1.0:
                im = im.resize((max(1, round(im.width * s)), max(1, round(im.height * s))), Image.BILINEAR)
            return np.asarray(im, dtype=float) / 255.0
    except OSError as exc:
        raise InputError(p, 0, "", f"image does not decode ({exc})") from None


def responses(image: FloatArray) -> list[FloatArray]:
    """Per scale, ``(pixels, 3)`` scale-normalised (L_x, L_y, ∇²L)."""
    out = []
    for s in SCALES:
        lx = ndimage.gaussian_filter(image, s, order=(0, 1)) * s
        ly = ndimage.gaussian_filter(image, s, order=(1, 0)) * s
        lap = ndimage.gaussian_laplace(image, s) * s * s
        out.append(np.column_stack([lx.ravel(), ly.ravel(), lap.ravel()]))
    return out


def channel_scales(images: list[FloatArray]) -> FloatArray:
    """(scales, 3) median absolute response per channel over the training images."""
    per = [responses(im) for im in images]
    return np.array([[np.median(np.abs(np.concatenate([p[k][:, c] for p in per]))) + 1e-6 for c in range(3)]
                     for k in range(len(SCALES))])


def crfh_descriptor(image: FloatArray, scales: FloatArray) -> FloatArray:
    """Joint ``BINS³`` histogram per scale, concatenated, square-rooted: ``(len(SCALES)·BINS³,)``."""
    hists = []
    for k, resp in enumerate(responses(image)):
        u = np.tanh(resp / scales[k])  # (-1, 1)
        idx = np.minimum(((u + 1.0) * 0.5 * BINS).astype(int), BINS - 1)
        flat = (idx[:, 0] * BINS + idx[:, 1]) * BINS + idx[:, 2]
        h = np.bincount(flat, minlength=BINS**3).astype(float)
        hists.append(h / h.sum())
    return np.sqrt(np.concatenate(hists))


def labelled_folder(folder: str | Path) -> list[tuple[Path, str]]:
    """``DIR/<class>/*.png|jpg``: (image, class) pairs, classes = sub-folder names."""
    root = Path(folder)
    pairs = [(f, d.name) for d in sorted(root.iterdir()) if d.is_dir()
             for f in sorted(d.iterdir()) if f.suffix.lower() in IMAGE_SUFFIXES]
    if not pairs:
        raise InputError(root, 0, "", "no images: expected DIR/<class>/*.png|*.jpg")
    return pairs


def train_camera(folder: str | Path, *, l2: float = 0.3, pairs: list[tuple[Path, str]] | None = None) -> LinearSceneClassifier:
    """Fit the camera classifier on a labelled image folder (or on the given (image, class) ``pairs`` of it)."""
    pairs = labelled_folder(folder) if pairs is None else pairs
    images = [grey_image(p) for p, _ in pairs]
    scales = channel_scales(images)
    x = np.stack([crfh_descriptor(im, scales) for im in images])
    classes = sorted({c for _, c in pairs})
    names = [f"s{s:g}_bin{b}" for s in SCALES for b in range(BINS**3)]
    return fit_linear_classifier(
        x, [c for _, c in pairs], kind="camera", classes=classes, feature_names=names, l2=l2, expand="linear",
        meta={"channel_scales": scales.tolist(), "images": len(pairs), "trained_on": str(folder),
              "command": f"semmap train-camera {folder}"},
    )


def split_holdout(
    pairs: list[tuple[Path, str]], *, fraction: float, rng: np.random.Generator
) -> tuple[list[tuple[Path, str]], list[tuple[Path, str]]]:
    """Stratified split: ``fraction`` of each class's images (at least one when it has two) held out."""
    train, test = [], []
    for cls in sorted({c for _, c in pairs}):
        items = [p for p in pairs if p[1] == cls]
        k = min(len(items) - 1, max(1, round(fraction * len(items)))) if fraction > 0 else 0
        pick = set(rng.choice(len(items), size=k, replace=False).tolist()) if k > 0 else set()
        for i, item in enumerate(items):
            (test if i in pick else train).append(item)
    return train, test


def camera_confusion(model: LinearSceneClassifier, pairs: list[tuple[Path, str]]) -> NDArray[np.float64]:
    """(C, C) counts on ``pairs``, rows = true class, columns = predicted, in ``model.classes`` order."""
    m = np.zeros((len(model.classes), len(model.classes)))
    for path, cls in pairs:
        probs = classify_image(model, path)
        m[model.classes.index(cls), model.classes.index(max(probs, key=probs.get))] += 1
    return m


def classify_image(model: LinearSceneClassifier, path: str | Path) -> dict[str, float]:
    """Appearance class → probability for one image file."""
    scales = np.asarray(model.meta["channel_scales"])
    return model.probs_dict(crfh_descriptor(grey_image(path), scales))
