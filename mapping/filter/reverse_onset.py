"""Where a reversal of the laser odometry may begin (``nodes.scan_odometry_reverse_stop_m``, issue 18).

``nodes.scan_odometry_reverse`` (:mod:`mapping.filter.reversed_odometry`) keeps a scan's match from the wheel
increment driven backwards when the forward match is refused and the reversed one converges, is well conditioned
and fits at least as well. In fr-clinic's long corridor (nodes 544-557, the robot cruising at 0.33 m/s, every
scan 0.2 m on from the last by the wheels) ICP slides back along the corridor from either start, to poses up to
0.4 m behind the last scan with 80-97 % inliers and conditioning 0.07-0.5, so the rule keeps 21 reversals there and
the chain loses 3.4 m over four node edges where the wheels are right to 0.1 m.

A wheel odometry that reports backing up as driving forward (FR079) still reports the robot's speed: a robot
stops before it backs, so its wheel step from one scan to the next falls near zero first. FR079's true reversals
(node edges 70, 76, 111-113) each follow such a stop (a wheel step of 0-12 mm within the eight scans before) or
continue a reversal kept a few scans earlier. :class:`ReverseOnset` counts the scans since the last wheel step
shorter than ``nodes.scan_odometry_reverse_stop_m`` or the last reversal kept; a reversal is allowed within
``nodes.scan_odometry_reverse_stop_scans`` of either. A log whose recorder drops the scans of a standing robot
(fr-clinic's scans are 0.2 m apart by the wheels, always) shows no stop, and there no reversal is kept.

Beyond the paper, whose edges are wheel odometry taken as given.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from mapping.config import NodeConfig
from mapping.geometry import relative_xy


class ReverseOnset:
    """Scans since the wheels last stood still or a reversal was kept (``nodes.scan_odometry_reverse_stop_m``)."""

    def __init__(self, config: NodeConfig) -> None:
        assert config.scan_odometry_reverse_stop_m is not None
        self.stop_m = config.scan_odometry_reverse_stop_m
        self.window = config.scan_odometry_reverse_stop_scans
        self._odom: np.ndarray | None = None
        self.since = math.inf  # scans since the last stop or kept reversal (none yet: a reversal must wait for a stop)

    def scan(self, odom: ArrayLike) -> None:
        """Every scan's wheel-odometry pose, in order (the motion filter's skipped scans too)."""
        pose = np.asarray(odom, dtype=float).reshape(3)
        if self._odom is not None:
            x, y = relative_xy(self._odom, pose)
            self.since = 0 if math.hypot(x, y) < self.stop_m else self.since + 1
        self._odom = pose

    def allows(self) -> bool:
        """Whether the current scan may keep a reversed match."""
        return self.since <= self.window

    def reversed(self) -> None:
        """A reversed match was kept: the reversal may go on."""
        self.since = 0
