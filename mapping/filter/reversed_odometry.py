"""Laser odometry that also tries the wheels' increment driven backwards (``nodes.scan_odometry_reverse``,
issue 18).

FR079's wheel odometry reports a stretch the robot drove backwards as driving forwards: at nodes 70, 76 and
111-113 the corrected log has the robot reverse about a metre per node while the raw odometry advances the same
distance with the same turn (the increment's translation negated, its rotation kept: backing along an arc of turn
θ moves the robot by ``−(d cos θ/2, d sin θ/2)`` where driving forward moves it by ``+(d cos θ/2, d sin θ/2)``).
The laser odometry (:class:`~mapping.filter.laser_odometry.ScanOdometry`) starts every scan's match from the
wheel increment and refuses a match farther than ``scan_odometry_max_shift_m`` from it, so there it keeps the
wrong increment, and the node-to-node match and the recovery search fail as well (two node scans a metre apart
while backing out of a room share 20-35 % inliers at the true pose): the chain is off by 2 m at each such node and
the closures do not always repair it (FR079 seed 1: 1.6 m).

With the option, a scan whose match from the wheel increment is refused is matched once more by ICP, from the
reversed increment (translation negated, rotation kept; the match from the increment is the refused one, whose pose
and inlier fraction the verdict's thresholds do not move), and the reversed match is kept
when it is converged, well conditioned (a corridor's degenerate match is not fused here: its along-axis would come
from the reversed wheels), within ``scan_odometry_max_shift_m`` / ``scan_odometry_max_turn_deg`` of the reversed
increment, has the inlier fraction ``scan_odometry_reverse_min_fitness`` and fits at least as well as the match
from the forward increment (within ``FITNESS_TIE``: from either start ICP often lands on the same, reversed,
pose). The threshold is below ``scan_odometry_min_fitness`` because a reversing robot's scans 0.2-0.3 m apart
share 73-87 % inliers on FR079 where a forward step shares over 90 %; the comparison with the forward match keeps
a reversed local minimum from replacing a forward match that was refused only for its inlier fraction (fr-clinic's
matches at the true pose have 59-87 %). The reversal is tried only when the increment moved more than half of
``scan_odometry_max_shift_m`` (nearer, the reversed guess lies within the bounds of the forward one already).

Beyond the paper, whose edges are wheel odometry taken as given.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from mapping.config import SemmapConfig
from mapping.filter.laser_odometry import ScanOdometry
from mapping.filter.reverse_onset import ReverseOnset
from mapping.filter.scan_matching import match_scans
from mapping.geometry import between, compose, wrap_angle

FloatArray = NDArray[np.float64]
FITNESS_TIE = 0.02  # inlier fractions this close are one pose reached from both starts


def reversed_increment(increment: FloatArray) -> FloatArray:
    """The wheel increment ``(x, y, θ)`` driven backwards: the translation negated, the rotation kept."""
    inc = np.asarray(increment, dtype=float).reshape(3)
    return np.array([-inc[0], -inc[1], inc[2]])


class ReversibleScanOdometry(ScanOdometry):
    """:class:`ScanOdometry` whose refused matches are tried again from the reversed wheel increment."""

    def __init__(self, config: SemmapConfig) -> None:
        super().__init__(config)
        self.reversed = 0  # scans whose match from the reversed increment was kept
        # nodes.scan_odometry_reverse_stop_m: a reversal begins after a wheel stop (mapping/filter/reverse_onset.py)
        self._onset = None if config.nodes.scan_odometry_reverse_stop_m is None else ReverseOnset(config.nodes)

    def push(self, points: FloatArray, odom: FloatArray, *, force: bool = False) -> FloatArray | None:
        if self._onset is not None:
            self._onset.scan(odom)
        return super().push(points, odom, force=force)

    def _match(self, points: FloatArray, guess: FloatArray, increment: FloatArray) -> FloatArray | None:
        pose = super()._match(points, guess, increment)
        nc, sm = self.config.nodes, self.config.scan_match
        if pose is not None or math.hypot(increment[0], increment[1]) <= nc.scan_odometry_max_shift_m / 2:
            return pose
        if self._ref is None or self._pose is None or len(points) < sm.min_points:
            return None
        if self._onset is not None and not self._onset.allows():  # cruising, not backing: no reversal here
            return None
        cfg = sm.model_copy(update={"correlative": "off", "min_fitness": 0.0, "min_conditioning": 0.0})
        pts = self._thinned(points)  # the points the forward match registers
        # The match from the forward increment is the one ScanOdometry._match just made (the same points, start and
        # cloud; ICP's iterations and the fitness do not depend on the verdict's min_fitness / min_conditioning,
        # only on the tolerances, which are the same unless nodes.scan_odometry_tolerance sets its own).
        forward = self.last_match
        if forward is None or nc.scan_odometry_tolerance is not None:
            forward = match_scans(self._ref, pts, initial=guess, config=cfg)
        back = compose(self._pose, reversed_increment(increment))
        res = match_scans(self._ref, pts, initial=back, config=cfg)
        d = between(back, res.pose)
        far = math.hypot(d[0], d[1]) > nc.scan_odometry_max_shift_m or abs(float(wrap_angle(d[2]))) > math.radians(
            nc.scan_odometry_max_turn_deg)
        if (not res.converged or far or res.conditioning < sm.min_conditioning
                or res.fitness < nc.scan_odometry_reverse_min_fitness or res.fitness < forward.fitness - FITNESS_TIE):
            return None
        if self._onset is not None:
            self._onset.reversed()
        self.reversed += 1
        return np.asarray(res.pose, dtype=float)
