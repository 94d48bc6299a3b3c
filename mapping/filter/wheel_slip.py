"""A wheel slip seen by a partial laser match (``nodes.scan_odometry_slip_deg``, issue 18).

The laser odometry (:mod:`mapping.filter.laser_odometry`) gives way to the wheel increment wherever a scan's match
to its rolling cloud falls short of ``nodes.scan_odometry_min_fitness``: where the wheels are right to a centimetre
and a fraction of a degree per step (fr-clinic), a partial match is the worse of the two. But wheels also slip, now
and then, by degrees within one step (ACES: 6.6° over 0.9 m going straight, at a doorway where the scans see much
that is new, so every match there is short of the threshold). A refused match keeps the wheels' turn error whole,
and ACES's laser odometry kept the wheels' heading drift (46° over the log, the wheels' 59°).

A partial match's rotation is still good (its heading comes from every wall in view, however few of its points
have partners), while its translation slides along what it sees. So a match short of the inlier fraction, but
converged, within the laser odometry's bounds, with at least ``nodes.scan_odometry_slip_min_fitness`` inliers, and
turned more than ``nodes.scan_odometry_slip_deg`` from the wheel increment, keeps its rotation and takes its
translation from the wheels. Below that turn the disagreement is within a partial match's own heading noise
(fr-clinic: 0.3° per step at the median, 0.9° at the 90th percentile), and the wheels are kept as before.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from mapping.config import SemmapConfig
from mapping.geometry import between, wrap_angle

FloatArray = NDArray[np.float64]


def wheel_slip_heading(match: FloatArray, guess: FloatArray, *, config: SemmapConfig) -> FloatArray | None:
    """The pose of a scan whose converged match ``match`` fell short of ``nodes.scan_odometry_min_fitness``: the
    wheels' position ``guess[:2]`` with the match's heading when the match turned more than
    ``nodes.scan_odometry_slip_deg`` from ``guess`` (a wheel slip); ``None`` (the wheel increment) otherwise or
    with the option off. Both poses are in the laser odometry's frame."""
    slip = config.nodes.scan_odometry_slip_deg
    if slip is None:
        return None
    turn = float(wrap_angle(between(guess, match)[2]))
    if abs(turn) <= math.radians(slip):
        return None
    return np.array([guess[0], guess[1], float(match[2])])
