"""Wheel slips in matches the laser odometry's verdict refuses (``nodes.scan_odometry_slip_oscillating``,
``nodes.scan_odometry_slip_max_turn_deg``, issue 18).

The slip rule (:mod:`mapping.filter.wheel_slip`) keeps a partial match's heading only when the match converged
within the laser odometry's bounds (:mod:`mapping.filter.laser_odometry`). On MIT CSAIL two other refusals keep
the wheels' heading where it is wrong by degrees, and the node-to-node match does not always repair it (nodes 250,
281, 284 of the log: 9-16° edges kept from the wheels):

- **ICP ran out of iterations.** The laser odometry's ICP stops when a step is below ``1e-4`` m and rad or the
  pose returns to where it was two iterations back; where the nearest neighbours cycle over three or more poses it
  runs to ``scan_match.max_iterations`` and is refused, although its pose sits at the minimum (CSAIL: 66 such
  scans, 4 of them converged with 200 iterations). With ``scan_odometry_slip_oscillating`` such a match, with
  ``scan_odometry_slip_min_fitness`` inliers and the inlier RMSE within ``scan_match.max_rmse``, is a slip
  candidate as a converged one is.
- **A slip larger than the turn bound.** CSAIL's wheels turn 8-20° wrong within one 0.2 s scan step while the
  robot drives (41 scans; the match, 0.01-0.1 m from the wheels' position, is right at 39 of them by the
  relations). Turning on the spot the same bound is what keeps Intel's matches that land 9-25° off (22 of 25
  scored there are wrong), so the bound is widened only while the wheels moved at least
  ``scan_odometry_slip_min_step_m`` since the last registered scan: with ``scan_odometry_slip_max_turn_deg`` a
  match turned beyond ``scan_odometry_max_turn_deg`` but within that bound is a slip candidate then.

A candidate keeps its rotation and takes its translation from the wheels, as
:func:`~mapping.filter.wheel_slip.wheel_slip_heading` does (turned more than ``scan_odometry_slip_deg`` from the
wheels, else the wheel increment); it still needs ``scan_odometry_max_shift_m``. Beyond the paper, whose edges are
wheel odometry taken as given.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from mapping.config import SemmapConfig
from mapping.filter.scan_matching import ScanMatchResult
from mapping.filter.wheel_slip import wheel_slip_heading
from mapping.geometry import between, wrap_angle

FloatArray = NDArray[np.float64]


def refused_slip_heading(res: ScanMatchResult, guess: FloatArray, increment: FloatArray, *,
                         config: SemmapConfig) -> FloatArray | None:
    """The pose of a scan whose laser-odometry match ``res`` (from ``guess``, the wheel ``increment`` composed on
    the last registered scan) the verdict refused, unconverged or beyond the bounds: the wheels' position with the
    match's heading when the match is a slip candidate (module docstring); ``None`` (the wheel increment)
    otherwise or with both options off."""
    nc, sm = config.nodes, config.scan_match
    wide = nc.scan_odometry_slip_max_turn_deg
    if nc.scan_odometry_slip_deg is None or (not nc.scan_odometry_slip_oscillating and wide is None):
        return None
    oscillating = (nc.scan_odometry_slip_oscillating and not res.converged and res.iterations >= sm.max_iterations
                   and res.rmse <= sm.max_rmse)
    if not (res.converged or oscillating) or res.fitness < nc.scan_odometry_slip_min_fitness:
        return None
    d = between(guess, res.pose)
    if math.hypot(d[0], d[1]) > nc.scan_odometry_max_shift_m:
        return None
    bound = nc.scan_odometry_max_turn_deg
    if wide is not None and math.hypot(increment[0], increment[1]) >= nc.scan_odometry_slip_min_step_m:
        bound = max(bound, wide)
    if abs(float(wrap_angle(d[2]))) > math.radians(bound):
        return None
    return wheel_slip_heading(res.pose, guess, config=config)
