"""Hand-crafted baselines of Urban-paper Table 2: bag-of-visual-words histograms of SIFT / ORB / SURF.

Per frame: up to ``n_features`` keypoints (OpenCV); a vocabulary of ``n_words`` by scikit-learn's
``MiniBatchKMeans`` (k-means++ seeding, ``random_state`` = the seed) over a seeded sample of all
descriptors; each frame's histogram of nearest words (L1 counts). The histograms then go through the
same similarity, graph and community code as the graph descriptors (the paper scores them with eq. 1).
ORB's binary descriptors are clustered as 0/1 vectors in Euclidean space (a common simplification of
binary k-majority, documented). SURF is patented and only in opencv-contrib's non-free build: it is
skipped with a message when the installed OpenCV lacks it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from sklearn.cluster import MiniBatchKMeans

Feature = Literal["sift", "orb", "surf"]


class FeatureUnavailable(RuntimeError):
    """The installed OpenCV has no such feature (SURF without opencv-contrib non-free)."""


def _detector(feature: Feature, n_features: int) -> cv2.Feature2D:
    if feature == "sift":
        return cv2.SIFT_create(nfeatures=n_features)
    if feature == "orb":
        return cv2.ORB_create(nfeatures=n_features)
    xf = getattr(cv2, "xfeatures2d", None)
    if xf is None or not hasattr(xf, "SURF_create"):
        raise FeatureUnavailable("SURF skipped: this OpenCV build has no xfeatures2d.SURF (non-free contrib)")
    try:
        return xf.SURF_create()
    except cv2.error as exc:  # contrib built without OPENCV_ENABLE_NONFREE
        raise FeatureUnavailable(f"SURF skipped: {exc}") from None


def frame_features(images: Sequence[np.ndarray], *, feature: Feature, n_features: int = 500) -> list[np.ndarray]:
    """Per-image (n_i, d) float32 local descriptors (ORB bits unpacked to 0/1)."""
    det = _detector(feature, n_features)
    out: list[np.ndarray] = []
    for img in images:
        gray = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        _, d = det.detectAndCompute(gray, None)
        if d is None:
            d = np.zeros((0, 256 if feature == "orb" else 128), np.uint8 if feature == "orb" else np.float32)
        out.append(np.unpackbits(d, axis=1).astype(np.float32) if feature == "orb" else d.astype(np.float32))
    return out


def bow_histograms(per_frame: list[np.ndarray], *, n_words: int, seed: int, sample: int = 20_000) -> np.ndarray:
    """(N, n_words) word counts per frame over a k-means vocabulary learnt from a sample drawn with SEED."""
    hist = np.zeros((len(per_frame), n_words), np.float32)
    if not any(len(f) for f in per_frame):
        return hist
    allf = np.concatenate([f for f in per_frame if len(f)])
    rng = np.random.default_rng(seed)
    pick = allf[rng.choice(len(allf), size=min(sample, len(allf)), replace=False)]
    k = min(n_words, len(pick))
    vocabulary = MiniBatchKMeans(n_clusters=k, random_state=seed).fit(pick)
    for i, f in enumerate(per_frame):
        if len(f):
            hist[i, :k] = np.bincount(vocabulary.predict(f), minlength=k)
    return hist


def bow_descriptors(
    image_paths: Sequence[Path], *, feature: Feature, n_words: int, n_features: int, seed: int
) -> np.ndarray:
    """BoW histograms of image files, ready for :func:`mapping.urban.pipeline.cluster_descriptors`."""
    images = []
    for p in image_paths:
        img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise ValueError(f"{p}: cannot read image")
        images.append(img)
    return bow_histograms(frame_features(images, feature=feature, n_features=n_features), n_words=n_words, seed=seed)
