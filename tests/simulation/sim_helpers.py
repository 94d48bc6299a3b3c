"""Helpers shared by the simulator tests (a uniquely named module, not conftest)."""

from __future__ import annotations

import numpy as np


def cell_of(floor, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The test's own world → pixel rule: column floor(x/res), row floor(H − y/res)."""
    xy = np.atleast_2d(xy)
    h = floor.occupied.shape[0]
    return np.floor(h - xy[:, 1] / floor.resolution).astype(int), np.floor(xy[:, 0] / floor.resolution).astype(int)
