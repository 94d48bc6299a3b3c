"""SE(2) helpers on plain numpy: composition, inversion, interpolation, angle wrapping.

Poses are ``(x, y, theta)`` with theta counter-clockwise in radians (ROS REP 103).
Batch functions take ``(N, 3)`` arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
_PI, _TAU = np.float64(np.pi), np.float64(2.0 * np.pi)


def wrap_angle(a: ArrayLike) -> FloatArray | float:
    """Wrap angles to ``[-pi, pi)``."""
    if type(a) is float or type(a) is np.float64:  # one angle: the same float64 operations on a numpy scalar
        return float((np.float64(a) + _PI) % _TAU - _PI)
    out = (np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi
    return float(out) if np.ndim(out) == 0 else out


def angle_gap_deg(a: float, b: float) -> float:
    """``|a − b|`` of two headings (radians) wrapped to ``[0, 180]`` degrees."""
    d = a - b
    return abs(math.degrees(math.atan2(math.sin(d), math.cos(d))))


def compose(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """``a ⊕ b``: pose ``b`` given in frame ``a`` expressed in ``a``'s parent frame. Broadcasts over ``(..., 3)``."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape == (3,) and b.shape == (3,):  # one pair: the same float64 operations on numpy scalars, 5x faster
        a0, a1, a2, b0, b1, b2 = a[0], a[1], a[2], b[0], b[1], b[2]
        c, s = np.cos(a2), np.sin(a2)
        return np.array([a0 + c * b0 - s * b1, a1 + s * b0 + c * b1, (a2 + b2 + _PI) % _TAU - _PI])
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    th = wrap_angle(a[..., 2] + b[..., 2])
    return np.stack([x, y, np.asarray(th)], axis=-1)


def inverse(a: ArrayLike) -> FloatArray:
    """``a⁻¹`` so that ``compose(a, inverse(a)) == 0``."""
    a = np.asarray(a, dtype=float)
    if a.shape == (3,):  # one pose: as compose's
        a0, a1, a2 = a[0], a[1], a[2]
        c, s = np.cos(a2), np.sin(a2)
        return np.array([-c * a0 - s * a1, s * a0 - c * a1, (-a2 + _PI) % _TAU - _PI])
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = -c * a[..., 0] - s * a[..., 1]
    y = s * a[..., 0] - c * a[..., 1]
    return np.stack([x, y, np.asarray(wrap_angle(-a[..., 2]))], axis=-1)


def between(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """``a⁻¹ ⊕ b``: pose ``b`` expressed in the frame of ``a`` (a relative motion)."""
    return compose(inverse(a), b)


def relative_xy(a: ArrayLike, b: ArrayLike) -> tuple[float, float]:
    """``between(a, b)[:2]`` for one pair, bit for bit (the same numpy float64 operations in the same order, on
    scalars): about 10x faster where a hot loop needs only the position of ``b`` in ``a``'s frame."""
    a0, a1, a2 = np.float64(a[0]), np.float64(a[1]), np.float64(a[2])  # type: ignore[index]
    b0, b1 = np.float64(b[0]), np.float64(b[1])  # type: ignore[index]
    c, s = np.cos(a2), np.sin(a2)
    ix = -c * a0 - s * a1  # inverse(a)
    iy = s * a0 - c * a1
    ith = (-a2 + np.pi) % (2.0 * np.pi) - np.pi
    c, s = np.cos(ith), np.sin(ith)  # compose(inverse(a), b)
    return float(ix + c * b0 - s * b1), float(iy + s * b0 + c * b1)


def interpolate(a: ArrayLike, b: ArrayLike, s: float) -> FloatArray:
    """Pose at fraction ``s`` in [0, 1] from ``a`` to ``b`` along the SE(2) geodesic ``a ⊕ exp(s·log(a⁻¹b))``."""
    d = between(a, b)
    return compose(a, exp_map(s * log_map(d)))


def log_map(p: ArrayLike) -> FloatArray:
    """SE(2) logarithm: pose ``(x, y, theta)`` to twist ``(vx, vy, w)``."""
    x, y, th = (float(v) for v in np.asarray(p, dtype=float))
    if abs(th) < 1e-9:
        return np.array([x, y, th])
    half = 0.5 * th
    k = half / np.tan(half)
    vx = k * x + half * y
    vy = -half * x + k * y
    return np.array([vx, vy, th])


def exp_map(v: ArrayLike) -> FloatArray:
    """SE(2) exponential: twist ``(vx, vy, w)`` to pose ``(x, y, theta)``."""
    vx, vy, w = (float(c) for c in np.asarray(v, dtype=float))
    if abs(w) < 1e-9:
        return np.array([vx, vy, w])
    s, c = np.sin(w), np.cos(w)
    x = (s * vx - (1.0 - c) * vy) / w
    y = ((1.0 - c) * vx + s * vy) / w
    return np.array([x, y, float(wrap_angle(w))])


def transform_points(pose: ArrayLike, pts: ArrayLike) -> FloatArray:
    """Map ``(N, 2)`` points from the frame of ``pose`` into its parent frame."""
    pose = np.asarray(pose, dtype=float)
    pts = np.asarray(pts, dtype=float).reshape(-1, 2)
    c, s = np.cos(pose[2]), np.sin(pose[2])
    rot = np.array([[c, -s], [s, c]])
    return pts @ rot.T + pose[:2]


def yaw_to_quaternion(theta: ArrayLike) -> FloatArray:
    """Yaw to quaternion ``(qx, qy, qz, qw)``; broadcasts to ``(..., 4)``."""
    th = np.asarray(theta, dtype=float)
    z = np.zeros_like(th)
    return np.stack([z, z, np.sin(th / 2.0), np.cos(th / 2.0)], axis=-1)


def quaternion_to_yaw(qx: float, qy: float, qz: float, qw: float) -> float:
    """Yaw (rotation about z) of a quaternion."""
    return float(np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz)))
