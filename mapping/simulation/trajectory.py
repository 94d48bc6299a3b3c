"""Drive a planned tour: true poses over time, and wheel odometry with drift.

The robot follows each leg at ``speed``, slowing where the path bends faster than ``turn_rate``,
turns in place at the start of each leg, pauses ``dwell_s`` at each visited room and, when
``pause_per_m`` > 0, ``pause_s`` at random points along the way (Poisson, uniform along the leg).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mapping.config import SimulationConfig
from mapping.geometry import between, wrap_angle
from mapping.simulation.tour_plan import TourPlan


@dataclass(frozen=True)
class Stop:
    """The robot stands at the anchor of ``room`` from ``t0`` to ``t1`` (visit number ``visit``)."""

    visit: int
    room: int
    t0: float
    t1: float


@dataclass(frozen=True)
class Trajectory:
    """Knots ``t`` ``(N,)`` increasing and poses ``(N, 3)`` (theta unwrapped); linear in between."""

    t: NDArray[np.float64]
    poses: NDArray[np.float64]
    stops: tuple[Stop, ...]

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def at(self, times: ArrayLike) -> NDArray[np.float64]:
        """True poses ``(M, 3)`` at ``times`` (theta wrapped to ``[-pi, pi)``)."""
        times = np.asarray(times, dtype=float).ravel()
        out = np.column_stack([np.interp(times, self.t, self.poses[:, k]) for k in range(3)])
        out[:, 2] = wrap_angle(out[:, 2])
        return out


def _leg_headings(leg: NDArray[np.float64]) -> NDArray[np.float64]:
    d = np.gradient(leg, axis=0) if len(leg) > 1 else np.zeros((1, 2))
    return np.unwrap(np.arctan2(d[:, 1], d[:, 0]))


def drive(plan: TourPlan, *, config: SimulationConfig, rng: np.random.Generator | None = None) -> Trajectory:
    """Time-parameterise the plan's legs into a :class:`Trajectory`; ``rng`` draws the pauses along the way
    (needed only when ``config.pause_per_m`` > 0)."""
    if config.pause_per_m > 0 and rng is None:
        raise ValueError("drive: pause_per_m > 0 needs an rng")
    ts: list[float] = [0.0]
    first = next((leg for leg in plan.legs if len(leg) > 1), None)
    th0 = float(_leg_headings(first)[0]) if first is not None else 0.0
    poses: list[NDArray[np.float64]] = [np.array([plan.start[0], plan.start[1], th0])]
    stops: list[Stop] = []
    for k, leg in enumerate(plan.legs):
        if len(leg) > 1:
            th = _leg_headings(leg)
            # Turn in place onto the leg, the short way round.
            cur = poses[-1][2]
            target = cur + float(wrap_angle(th[0] - cur))
            th = th - th[0] + target
            if abs(target - cur) > 1e-9:
                ts.append(ts[-1] + abs(target - cur) / config.turn_rate)
                poses.append(np.array([poses[-1][0], poses[-1][1], target]))
            seg = np.linalg.norm(np.diff(leg, axis=0), axis=1)
            dth = np.abs(np.diff(th))
            dt = np.maximum(seg / config.speed, dth / config.turn_rate)
            keep = dt > 1e-9
            steps = dt[keep]
            knots = np.column_stack([leg[1:][keep], th[1:][keep]])
            if config.pause_per_m > 0 and rng is not None and len(steps) > 1:
                # Pause at sample i: the pose is repeated pause_s later (never at the arrival: dwell_s is there).
                n = min(int(rng.poisson(config.pause_per_m * float(seg[keep].sum()))), len(steps) - 1)
                at = np.sort(rng.choice(len(steps) - 1, size=n, replace=False))
                knots = np.insert(knots, at + 1, knots[at], axis=0)
                steps = np.insert(steps, at + 1, config.pause_s)
            t_leg = ts[-1] + np.cumsum(steps)
            ts.extend(t_leg.tolist())
            poses.extend(knots)
        t_arrive = ts[-1]
        if config.dwell_s > 0:
            ts.append(t_arrive + config.dwell_s)
            poses.append(poses[-1].copy())
        stops.append(Stop(k, plan.visits[k], t_arrive, ts[-1]))
    return Trajectory(np.array(ts), np.array(poses), tuple(stops))


def simulate_odometry(
    true_poses: NDArray[np.float64], *, config: SimulationConfig, rng: np.random.Generator
) -> NDArray[np.float64]:
    """Wheel odometry ``(N, 3)`` from true poses: each step's relative motion corrupted, then chained.

    Error variance grows with the step's travel d and turn |dθ| (rate-independent, as in the
    odometry motion model of Thrun et al., Probabilistic Robotics §5.4): translation std
    ``odom_trans_noise·sqrt(d)``, heading std ``sqrt(odom_rot_noise²·|dθ| + odom_drift_per_m²·d)``.
    Then the systematic error of miscalibrated wheels, the same on every step: translation times
    ``1 + odom_scale_bias``, turn times ``1 + odom_turn_bias``, plus ``odom_curvature_bias·d`` of heading.
    Starts at ``(0, 0, 0)``.
    """
    rel = between(true_poses[:-1], true_poses[1:])
    d = np.hypot(rel[:, 0], rel[:, 1])
    turn = np.abs(rel[:, 2])
    n = len(rel)
    scale = 1.0 + config.odom_trans_noise * rng.standard_normal(n) / np.sqrt(np.maximum(d, 1e-9))
    # A perpendicular slip of the same size keeps the error isotropic in the plane.
    slip = config.odom_trans_noise * np.sqrt(d) * rng.standard_normal(n)
    rot_std = np.sqrt(config.odom_rot_noise**2 * turn + config.odom_drift_per_m**2 * d)
    noisy = rel.copy()
    noisy[:, 0] = rel[:, 0] * scale - rel[:, 1] / np.maximum(d, 1e-9) * slip
    noisy[:, 1] = rel[:, 1] * scale + rel[:, 0] / np.maximum(d, 1e-9) * slip
    noisy[d < 1e-9, :2] = 0.0
    noisy[:, 2] = rel[:, 2] + rot_std * rng.standard_normal(n)
    if config.odom_scale_bias or config.odom_turn_bias or config.odom_curvature_bias:
        noisy[:, :2] *= 1.0 + config.odom_scale_bias
        noisy[:, 2] += config.odom_turn_bias * rel[:, 2] + config.odom_curvature_bias * d
    # Chain the steps (compose, vectorised): heading is the running sum, positions the rotated increments.
    heading = np.concatenate([[0.0], np.cumsum(noisy[:, 2])])
    c, s = np.cos(heading[:-1]), np.sin(heading[:-1])
    step = np.column_stack([c * noisy[:, 0] - s * noisy[:, 1], s * noisy[:, 0] + c * noisy[:, 1]])
    xy = np.vstack([np.zeros((1, 2)), np.cumsum(step, axis=0)])
    return np.column_stack([xy, wrap_angle(heading)])
