"""StereoSGBM depth on a rendered textured pair, and the SIFT/ORB bag-of-words baselines."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.urban.baselines import FeatureUnavailable, bow_histograms, frame_features
from mapping.urban.centroids import disparity_sgbm
from mapping.urban.synthetic_scene import AREA_STYLES, BUILDING, make_street, render, rig_for


def test_sgbm_depth_matches_rendered_geometry() -> None:
    rig = rig_for(480, 360)
    street = make_street(AREA_STYLES[0], 100.0, np.random.default_rng(1))
    labels, depth, left = render(street, 20.0, rig, rgb=True)
    _, _, right = render(street, 20.0, rig, lateral=-rig.baseline, rgb=True)
    disp = disparity_sgbm(left[..., ::-1].copy(), right[..., ::-1].copy(), num_disparities=32, block_size=5)
    valid = (disp > 0) & (labels == BUILDING) & (depth < 15.0)  # d ≥ 1.9 px at B = 0.12 m
    assert valid.sum() > 5000
    z = rig.fx * rig.baseline / disp[valid]
    rel = np.abs(z - depth[valid]) / depth[valid]
    assert np.median(rel) < 0.1  # SGM on the facades within 10 % of the true range
    assert abs(np.median((z - depth[valid]) / depth[valid])) < 0.03  # and unbiased


@pytest.mark.parametrize("feature", ["sift", "orb"])
def test_bow_histograms_separate_textures(feature: str) -> None:
    rig = rig_for(240, 180)
    rng = np.random.default_rng(0)
    images = []
    for style in (AREA_STYLES[0], AREA_STYLES[2]):
        street = make_street(style, 60.0, rng)
        images += [render(street, s, rig, rgb=True)[2] for s in (0.0, 4.0, 8.0)]
    feats = frame_features(images, feature=feature, n_features=300)  # type: ignore[arg-type]
    assert all(len(f) > 20 for f in feats)
    hist = bow_histograms(feats, n_words=30, seed=0)
    assert hist.shape == (6, 30) and np.all(hist.sum(1) == [len(f) for f in feats])
    assert np.array_equal(bow_histograms(feats, n_words=30, seed=0), hist)  # the seed fixes the vocabulary
    h = hist / np.linalg.norm(hist, axis=1, keepdims=True)
    sim = h @ h.T
    within = (sim[0, 1] + sim[3, 4]) / 2
    across = (sim[0, 3] + sim[1, 4]) / 2
    assert within > across  # neighbouring frames of one street share words more than two areas do


def test_surf_is_skipped_with_a_message_when_absent() -> None:
    import cv2

    if hasattr(cv2, "xfeatures2d") and hasattr(cv2.xfeatures2d, "SURF_create"):
        pytest.skip("this OpenCV has SURF")
    with pytest.raises(FeatureUnavailable, match="SURF skipped"):
        frame_features([np.zeros((10, 10), np.uint8)], feature="surf")
