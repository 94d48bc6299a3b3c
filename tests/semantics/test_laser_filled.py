"""Laser features on degenerate and real-looking scans (no NaN, short no-return runs filled), and scans cast in a plan."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.semantics.laser_features import (
    ALL_NAMES,
    FEATURE_NAMES,
    FILL_DEG,
    FILLED,
    fill_short_misses,
    model_features,
    scan_features,
    select_features,
)
from mapping.semantics.laser_real import plan_cast_scans

ANGLES = np.linspace(-np.pi / 2, np.pi / 2, 181)


@pytest.mark.parametrize("value", [0.0, 0.01])
def test_a_scan_of_zero_ranges_has_finite_features(value: float) -> None:
    # A pose inside a wall (or a sensor reporting 0 for every beam): log(mean range) was -inf.
    f = scan_features(np.full(181, value), ANGLES, range_max=30.0, filled=True)
    assert f.shape == (len(ALL_NAMES),)
    bad = [ALL_NAMES[i] for i in np.flatnonzero(~np.isfinite(f))]
    assert bad == []


def test_log_mean_range_is_floored_like_the_inverse_range() -> None:
    i = FEATURE_NAMES.index("log_mean_range")
    f = scan_features(np.full(181, 0.0), ANGLES, range_max=30.0)
    assert f[i] == pytest.approx(np.log(0.05))


def test_short_no_return_runs_are_interpolated_and_wide_ones_kept() -> None:
    r = np.full(181, 3.0)
    miss = np.zeros(181, dtype=bool)
    miss[20:23] = True  # 3° between returns of 3 m: a failed return
    miss[100:130] = True  # 30°: open (a door, glass front, corridor end)
    r[miss] = 15.0
    r[19], r[23] = 2.0, 4.0
    out, left = fill_short_misses(r, miss, ANGLES)
    np.testing.assert_allclose(out[20:23], [2.5, 3.0, 3.5])  # 2 m → 4 m over four beam steps
    assert (out[100:130] == 15.0).all() and left[100:130].all() and not left[20:23].any()
    # Exactly FILL_DEG wide is filled; one beam more is not.
    for width, filled in ((int(FILL_DEG), True), (int(FILL_DEG) + 1, False)):
        m = np.zeros(181, dtype=bool)
        m[50 : 50 + width] = True
        out, left = fill_short_misses(np.where(m, 15.0, 3.0), m, ANGLES)
        assert (not left.any()) == filled and (out[50] == 3.0) == filled


def test_filled_features_of_a_corridor_with_failed_returns_match_the_clean_corridor() -> None:
    # A straight corridor 2 m wide along the heading; the clean scan against the same scan with a failed return
    # every 12°: the plain polygon features see spikes, the filled ones do not.
    half = 1.0 / np.maximum(np.abs(np.sin(ANGLES)), 1e-6)
    clean = np.minimum(half, 30.0)
    dropped = clean.copy()
    dropped[5:-5:12] = np.inf
    names = ["compactness", "std_diff", "gaps_1.5m", "no_return_fraction"]
    plain = [select_features(scan_features(s, ANGLES, range_max=30.0, filled=True), names) for s in (clean, dropped)]
    filled = [model_features(s, ANGLES, range_max=30.0, names=[FILLED + n for n in names]) for s in (clean, dropped)]
    assert np.abs(plain[1] - plain[0]).max() > 0.05
    np.testing.assert_allclose(filled[1], filled[0], atol=0.02)


def test_a_model_of_plain_features_reads_the_same_columns() -> None:
    rng = np.random.default_rng(0)
    r = 1.0 + 4.0 * rng.random(181)
    r[rng.random(181) < 0.05] = np.inf
    full = scan_features(r, ANGLES, range_max=30.0, filled=True)
    np.testing.assert_array_equal(full[: len(FEATURE_NAMES)], scan_features(r, ANGLES, range_max=30.0))
    np.testing.assert_array_equal(model_features(r, ANGLES, range_max=30.0, names=list(FEATURE_NAMES[:30])),
                                  full[:30])


def test_plan_cast_scans_turn_the_beams_by_the_pose_heading() -> None:
    # A 5 m x 4 m box (0.05 m/px, one-pixel walls); from (1, 1) the beams along +x and +y end at the far walls.
    occupied = np.zeros((80, 100), dtype=bool)
    occupied[[0, -1], :] = True
    occupied[:, [0, -1]] = True
    beams = np.array([0.0, np.pi / 2])
    east_north = plan_cast_scans(occupied, 0.05, np.array([1.0, 1.0, 0.0]), beams, 30.0)
    np.testing.assert_allclose(east_north, [3.95, 2.95], atol=0.06)
    # Heading north: the first beam now looks north, the second west (the wall at x = 0.05 m).
    north_west = plan_cast_scans(occupied, 0.05, np.array([1.0, 1.0, np.pi / 2]), beams, 30.0)
    np.testing.assert_allclose(north_west, [2.95, 0.95], atol=0.06)
