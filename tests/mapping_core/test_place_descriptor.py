"""Scan Context's distance over all shifts at once gives the shift-by-shift loop's distance and heading, bit for bit."""

from __future__ import annotations

import numpy as np

from mapping.filter.place_recognition import _descriptor_distance_loop, descriptor_distance, scan_context


def test_binary_descriptor_distance_equals_the_loop_bit_for_bit() -> None:
    """Random 0/1 descriptors of several sizes and densities (empty ones, shifted copies) and descriptors of random
    point clouds; a non-binary pair takes the loop itself."""
    rng = np.random.default_rng(0)
    for case in range(600):
        rings, sectors = [(20, 60), (5, 12), (3, 7)][case % 3]
        p = rng.uniform()
        a = (rng.uniform(size=(rings, sectors)) < p * rng.uniform()).astype(float)
        b = (rng.uniform(size=(rings, sectors)) < p * rng.uniform()).astype(float)
        if case % 5 == 0:
            b = np.roll(a, int(rng.integers(sectors)), axis=1)
        if case % 7 == 0:
            pts = rng.normal(size=(int(rng.integers(1, 400)), 2)) * rng.uniform(1, 8)
            turned = pts @ np.array([[0.9, 0.1], [-0.1, 0.9]]) + rng.normal(size=2)
            a = scan_context(pts, rings=rings, sectors=sectors)
            b = scan_context(turned, rings=rings, sectors=sectors)
        got, want = descriptor_distance(a, b), _descriptor_distance_loop(a, b)
        assert got == want and np.signbit(got[1]) == np.signbit(want[1])
    a = rng.uniform(size=(20, 60))
    assert descriptor_distance(a, a[:, ::-1]) == _descriptor_distance_loop(a, a[:, ::-1])
