"""Synthetic laser scans for the core tests: an analytic ray-caster against line-segment layouts."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from numpy.typing import NDArray


def _box(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float, float, float]]:
    return [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]


@dataclass(frozen=True)
class Layout:
    """Walls as ``(S, 4)`` segments ``x0 y0 x1 y1``, and a ray-caster over them."""

    segments: NDArray[np.float64]

    def cast(
        self,
        pose: NDArray[np.float64] | tuple[float, float, float],
        *,
        rng: np.random.Generator,
        beams: int = 181,
        fov: float = np.pi,
        range_max: float = 10.0,
        noise: float = 0.01,
    ) -> NDArray[np.float64]:
        """Returned beams ``(m, 2)`` in the robot frame of ``pose`` (beams with no hit are dropped)."""
        x, y, th = (float(v) for v in pose)
        ang = th + np.linspace(-fov / 2, fov / 2, beams)
        d = np.column_stack([np.cos(ang), np.sin(ang)])  # (B, 2)
        p = self.segments[:, :2]
        e = self.segments[:, 2:] - p  # (S, 2)
        w = p - np.array([x, y])  # (S, 2)
        # Solve o + r d = p + u e for r (range) and u (position on the segment) with 2D cross products.
        den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]  # (B, S)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = (w[None, :, 0] * e[None, :, 1] - w[None, :, 1] * e[None, :, 0]) / den
            u = (w[None, :, 0] * d[:, None, 1] - w[None, :, 1] * d[:, None, 0]) / den
        hit = (np.abs(den) > 1e-12) & (r > 1e-6) & (u >= 0.0) & (u <= 1.0)
        r = np.where(hit, r, np.inf).min(axis=1)
        ok = r <= range_max
        r = r[ok] + rng.normal(0.0, noise, int(ok.sum()))
        a = ang[ok] - th
        return np.column_stack([r * np.cos(a), r * np.sin(a)])


def two_rooms_segments() -> NDArray[np.float64]:
    """Rooms A [0,5.9]×[0,5] and B [6.1,12]×[0,5] behind a 0.2 m thick wall with a door at y∈[0.4,1.3].

    The wall has thickness so its two faces are distinct surfaces (as in a building): a zero-thickness
    wall would make both rooms' scans share points.
    """
    segs = [(0, 0, 12, 0), (12, 0, 12, 5), (12, 5, 0, 5), (0, 5, 0, 0)]
    segs += _box(5.9, 0.0, 6.1, 0.4) + _box(5.9, 1.3, 6.1, 5.0)
    segs += _box(1.0, 3.4, 1.8, 4.0) + _box(9.5, 3.5, 10.5, 4.2)
    return np.array(segs, dtype=float)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def room() -> Layout:
    """An 8×6 m room with a cabinet and a pillar, so every scan pins down x, y and θ."""
    segs = _box(0, 0, 8, 6) + _box(2.0, 3.0, 2.6, 3.5) + _box(5.5, 1.0, 5.8, 1.3)
    segs += [(0.0, 4.5, 1.2, 4.5)]  # a shelf sticking out of the wall
    return Layout(np.array(segs, dtype=float))


@pytest.fixture
def corridor() -> Layout:
    """A 2 m wide, 60 m long corridor: with a 10 m laser its ends are out of range (degenerate)."""
    return Layout(np.array(_box(0, 0, 60, 2), dtype=float))


@pytest.fixture
def two_rooms() -> Layout:
    return Layout(two_rooms_segments())
