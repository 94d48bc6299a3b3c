"""SE(2) helpers: property tests for composition, inversion and interpolation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mapping.geometry import (
    angle_gap_deg,
    between,
    compose,
    exp_map,
    interpolate,
    inverse,
    log_map,
    relative_xy,
    wrap_angle,
)

coord = st.floats(-50, 50, allow_nan=False)
angle = st.floats(-np.pi, np.pi, allow_nan=False, exclude_max=True)
pose = st.tuples(coord, coord, angle).map(np.array)


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    d = np.asarray(a) - np.asarray(b)
    d[..., 2] = wrap_angle(d[..., 2])
    return bool(np.allclose(d, 0.0, atol=1e-7))


@given(pose)
def test_inverse_cancels(p: np.ndarray) -> None:
    assert _close(compose(p, inverse(p)), np.zeros(3))


@given(pose, pose, pose)
def test_compose_is_associative(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> None:
    assert _close(compose(compose(a, b), c), compose(a, compose(b, c)))


@given(pose, pose)
def test_relative_xy_is_between_bit_for_bit(a: np.ndarray, b: np.ndarray) -> None:
    x, y = between(a, b)[:2]
    assert relative_xy(a, b) == (x, y)  # exact: the co-visibility test is a threshold on these


def test_relative_xy_is_between_bit_for_bit_on_many_poses() -> None:
    rng = np.random.default_rng(0)
    a = rng.uniform([-200, -200, -np.pi], [200, 200, np.pi], size=(20_000, 3))
    b = a + rng.normal(0.0, [5.0, 5.0, 1.0], size=a.shape)
    expected = between(a, b)[:, :2]
    got = np.array([relative_xy(p, q) for p, q in zip(a, b)])
    assert np.array_equal(got, expected)


@given(pose, pose)
def test_between_recovers_b(a: np.ndarray, b: np.ndarray) -> None:
    assert _close(compose(a, between(a, b)), b)


@given(st.tuples(coord, coord, st.floats(-3.0, 3.0)).map(np.array))
def test_exp_log_roundtrip(p: np.ndarray) -> None:
    assert _close(exp_map(log_map(p)), p)


@given(pose, pose)
def test_interpolate_endpoints(a: np.ndarray, b: np.ndarray) -> None:
    assert _close(interpolate(a, b, 0.0), a)
    assert _close(interpolate(a, b, 1.0), b)


def test_interpolate_midpoint_of_a_turn_lies_on_the_arc() -> None:
    # Quarter circle of radius 1 about (0, 1): the midpoint is at 45 degrees.
    a = np.array([0.0, 0.0, 0.0])
    b = np.array([1.0, 1.0, np.pi / 2])
    m = interpolate(a, b, 0.5)
    assert np.allclose(m, [np.sin(np.pi / 4), 1 - np.cos(np.pi / 4), np.pi / 4])


def test_angle_gap_is_the_wrapped_absolute_difference_in_degrees() -> None:
    assert angle_gap_deg(math.radians(170.0), math.radians(-170.0)) == pytest.approx(20.0)
    assert angle_gap_deg(0.0, math.pi / 2) == pytest.approx(90.0)
    assert angle_gap_deg(3 * math.pi, 0.0) == pytest.approx(180.0)
    assert angle_gap_deg(0.25, 0.25) == 0.0


def test_one_pose_equals_the_batch_bit_for_bit() -> None:
    # compose / inverse / between of one (3,) pose and wrap_angle of one angle take a scalar path: the same
    # float64 operations as the batch's rows, bit for bit (the speed-tour hashes rest on it)
    rng = np.random.default_rng(1)
    a = rng.uniform([-1e4, -1e4, -4.0], [1e4, 1e4, 4.0], size=(20_000, 3))
    a[::7, 2] = rng.choice([np.pi, -np.pi, 0.0, -0.0, np.pi / 2, 3 * np.pi, np.nextafter(np.pi, 0.0)], len(a[::7]))
    b = np.concatenate([a[1:], a[:1]]) * rng.choice([1.0, 1e-3], size=(len(a), 1))
    for one, batch in ((compose, compose(a, b)), (between, between(a, b))):
        assert np.array_equal(np.array([one(p, q) for p, q in zip(a, b)]), batch)
    assert np.array_equal(np.array([inverse(p) for p in a]), inverse(a))
    angles = a[:, 2] * 7.0
    assert np.array_equal(np.array([wrap_angle(float(t)) for t in angles]), wrap_angle(angles))
    assert np.array_equal(np.array([wrap_angle(t) for t in angles]), wrap_angle(angles))  # np.float64
