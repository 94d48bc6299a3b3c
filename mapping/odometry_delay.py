"""A log's laser-vs-odometry delay estimated from the log alone (issue 18): the laser odometry's own full matches
against the wheels' heading change read a trial delay before each scan's stamp.

A laser stamped ``d`` seconds after the odometry it belongs with (MIT CSAIL's, 0.12 s by the relations) sees the
robot where the odometry was ``d`` earlier: while the robot turns, the wheel increment between two scans read at
their own stamps is then a scan step ahead of what the laser saw. ``nodes.odometry_delay_s`` corrects this by
hand (:class:`mapping.odometry.ScanPoser`); this module finds the value without ground truth. Every scan is fed
to :class:`mapping.filter.laser_odometry.ScanOdometry` exactly as the mapper feeds it (motion filter, ICP to the
rolling cloud from the wheel increment at the stamp); for each scan whose match is kept as a full match (no
wheel fallback, no slip, no partial match) the matched heading change since the previous tracked scan is
compared with the wheels' heading change between the two scans' stamps minus ``d``, for each ``d`` of a grid.
The delay is the ``d`` whose mean absolute difference is least.

Beyond the papers (Kümmerle et al. 2009's logs are evaluated as stamped; GMapping reads the odometry at the
scan's stamp). The matches start from the wheel increment, and those more than ``nodes.scan_odometry_max_turn_deg``
from it are refused, so with the increment at the stamps the fast turns where a delay shows most are partly left
out and the estimate leans towards 0 (one pass: MIT CSAIL 0.10 s, FR079 0.12, against 0.12 and 0.14 from the
relations); a second pass registers the scans again from the wheel guesses read the first estimate before each
stamp (``PASSES``; CSAIL 0.12, FR079 0.13). The wheels between two scans are the scans' own interpolated odometry.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict

from mapping.config import SemmapConfig
from mapping.events import AnyEvent
from mapping.filter.laser_odometry import ScanOdometry
from mapping.filter.scan_matching import scan_points
from mapping.geometry import wrap_angle
from mapping.odometry import posed_scans, poses_at

FloatArray = NDArray[np.float64]
DEFAULT_DELAYS_S: tuple[float, ...] = tuple(round(0.01 * k, 2) for k in range(26))  # 0 to 0.25 s by 0.01
# Registration passes (:func:`estimate_delay`): the second, with the first's delay in the wheel guesses, moves
# MIT CSAIL 0.10 -> 0.12 s and FR079 0.12 -> 0.13 (relations: 0.12, 0.14); a third changes neither.
PASSES = 2


class MatchedTurns(BaseModel):
    """The laser odometry's full matches: each one's previous and own scan stamp (s) and matched heading change
    (rad), with every scan's stamp and wheel heading (rad, unwrapped) to read the wheels at any time."""

    model_config = ConfigDict(arbitrary_types_allowed=True, frozen=True)

    t_prev: FloatArray
    t: FloatArray
    dtheta: FloatArray
    scan_t: FloatArray
    scan_heading: FloatArray


class DelayEstimate(BaseModel):
    """The estimated delay (s: the odometry belongs ``delay_s`` before each scan's stamp), the grid tried, the
    mean |wheels − match| heading difference (deg) at each, and how many full matches scored it."""

    model_config = ConfigDict(frozen=True)

    delay_s: float
    delays_s: list[float]
    scores_deg: list[float]
    matches: int
    scans: int
    passes: int = 1  # registration passes run: fewer than asked when one found the delay it started from


def matched_turns(scans: Sequence[tuple[float, FloatArray, FloatArray]], config: SemmapConfig, *,
                  guess_delay_s: float = 0.0) -> MatchedTurns:
    """Register ``(stamp, (m, 2) base-frame points, wheel-odometry pose at the stamp)`` scans by the laser odometry
    and collect its full matches' heading changes (:class:`MatchedTurns`). ``guess_delay_s``: the laser odometry
    reads each scan's wheel pose (its motion filter and ICP start) that much before the stamp, as the mapper does
    with ``nodes.odometry_delay_s``; the wheel headings kept for scoring stay those at the stamps."""
    lo = ScanOdometry(config)
    stamps = np.array([t for t, _, _ in scans])
    at_stamp = np.array([odom for _, _, odom in scans]).reshape(-1, 3)
    guesses = at_stamp if not guess_delay_s or not len(scans) else poses_at(stamps, at_stamp, stamps - guess_delay_s)
    min_fitness = config.nodes.scan_odometry_min_fitness
    t_prev: list[float] = []
    t_now: list[float] = []
    dth: list[float] = []
    scan_t: list[float] = []
    scan_th: list[float] = []
    last_t: float | None = None
    for (t, points, odom), guess in zip(scans, guesses):
        scan_t.append(float(t))
        scan_th.append(float(odom[2]))
        before = lo.last_tracked
        registered, slips = lo.registered, lo.slips
        lo.last_match = None
        pose = lo.push(points, guess)
        if pose is None:  # the motion filter skipped it
            continue
        res = lo.last_match
        full = (before is not None and last_t is not None and lo.registered > registered and lo.slips == slips
                and res is not None and res.converged and res.fitness >= min_fitness)
        if full:
            assert before is not None and last_t is not None
            t_prev.append(last_t)
            t_now.append(float(t))
            dth.append(float(wrap_angle(pose[2] - before[0][2])))
        last_t = float(t)
    return MatchedTurns(t_prev=np.array(t_prev), t=np.array(t_now), dtheta=np.array(dth), scan_t=np.array(scan_t),
                        scan_heading=np.unwrap(np.array(scan_th)))


def delay_scores(turns: MatchedTurns, delays_s: Sequence[float]) -> FloatArray:
    """Mean |wheel heading change between the stamps minus ``d`` − matched heading change| (deg) for each ``d``."""
    out = np.full(len(delays_s), np.nan)
    if len(turns.t) == 0:
        return out
    for k, d in enumerate(delays_s):
        a = np.interp(turns.t_prev - d, turns.scan_t, turns.scan_heading)
        b = np.interp(turns.t - d, turns.scan_t, turns.scan_heading)
        out[k] = float(np.degrees(np.abs(wrap_angle((b - a) - turns.dtheta))).mean())
    return out


def estimate_delay(scans: Iterable[tuple[float, FloatArray, FloatArray]], config: SemmapConfig | None = None, *,
                   delays_s: Sequence[float] = DEFAULT_DELAYS_S, passes: int = PASSES) -> DelayEstimate:
    """The delay of ``(stamp, points, odometry)`` scans (:func:`matched_turns`, :func:`delay_scores`); the least
    score's delay, 0 when no full match scored. Each pass after the first registers the scans again with the
    previous pass's delay applied to the laser odometry's wheel guesses (``guess_delay_s``), so the fast turns its
    turn bound refused at the stamps' guesses can score; the last pass's estimate and curve are returned. A pass
    that finds the delay it started from ends the passes early (``DelayEstimate.passes``): the next would repeat it."""
    listed = list(scans)
    cfg = config or SemmapConfig()
    best, scores, turns, run = 0.0, np.full(len(delays_s), np.nan), None, 0
    for run in range(1, max(passes, 1) + 1):
        turns = matched_turns(listed, cfg, guess_delay_s=best)
        scores = delay_scores(turns, delays_s)
        found = float(delays_s[int(np.nanargmin(scores))]) if len(turns.t) else 0.0
        # A pass that finds the delay it started from is a fixed point: the next would register the same scans
        # with the same guesses and give the same turns and scores, so it is not run.
        repeat, best = found == best, found
        if repeat:
            break
    assert turns is not None
    return DelayEstimate(delay_s=best, delays_s=[float(d) for d in delays_s],
                         scores_deg=[round(float(s), 4) for s in scores], matches=len(turns.t),
                         scans=len(turns.scan_t), passes=run)


def estimate_log_delay(events: Iterable[AnyEvent], config: SemmapConfig | None = None, *,
                       delays_s: Sequence[float] = DEFAULT_DELAYS_S, max_scans: int | None = None,
                       passes: int = PASSES) -> DelayEstimate:
    """The delay of a time-ordered event stream (its scans posed at their stamps, :func:`mapping.odometry.posed_scans`;
    the first ``max_scans`` of them when given)."""
    def scans() -> Iterable[tuple[float, FloatArray, FloatArray]]:
        for k, (scan, odom) in enumerate(posed_scans(events)):
            if max_scans is not None and k >= max_scans:
                return
            yield scan.t, scan_points(scan), np.asarray(odom, dtype=float)
    return estimate_delay(scans(), config, delays_s=delays_s, passes=passes)


def with_estimated_delay(config: SemmapConfig, events: Iterable[AnyEvent]) -> SemmapConfig:
    """``config`` with ``nodes.odometry_delay_auto`` resolved: ``nodes.odometry_delay_s`` set to the delay
    :func:`estimate_log_delay` finds in ``events`` (the whole log) and the flag cleared; unchanged when it is off."""
    if not config.nodes.odometry_delay_auto:
        return config
    delay = estimate_log_delay(events, config).delay_s
    nodes = config.nodes.model_copy(update={"odometry_delay_s": delay, "odometry_delay_auto": False})
    return config.model_copy(update={"nodes": nodes})
