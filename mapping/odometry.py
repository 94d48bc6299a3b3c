"""The base pose of a scan: odometry interpolated in SE(2) at the scan's time.

Contract (``shared/spec/tour-log.md``): "Its base pose is the odometry interpolated in SE(2)
at the scan's t (the latest odometry when none follows yet)". Between two odometry
readings the pose follows the SE(2) geodesic (:func:`mapping.geometry.interpolate`);
after the last reading it holds the last one; before the first reading it holds the
first one (the contract leaves that case open; holding is the only choice that needs no
extrapolation).

Two ways to use it:

* incremental — :class:`OdometryInterpolator` takes events one at a time; ``pose_at(t)``
  answers with what has been seen so far, and :class:`ScanPoser` holds a scan back until
  the odometry that follows it arrives (or :meth:`ScanPoser.flush` at the end of the tour);
* batch — :func:`poses_at` over arrays of times.

Both give the same poses for a time-ordered stream once every scan has been released.
"""

from __future__ import annotations

from bisect import bisect_right
from collections import deque
from collections.abc import Iterable, Iterator

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mapping.events import AnyEvent, OdometryEvent, ScanEvent
from mapping.geometry import interpolate

FloatArray = NDArray[np.float64]


def _interp_pair(t0: float, p0: FloatArray, t1: float, p1: FloatArray, t: float) -> FloatArray:
    if t1 <= t0:
        # Two readings at one time: the later one is the newer estimate.
        return p1.copy()
    s = (t - t0) / (t1 - t0)
    return interpolate(p0, p1, float(min(max(s, 0.0), 1.0)))


def poses_at(odom_t: ArrayLike, odom_poses: ArrayLike, query_t: ArrayLike) -> FloatArray:
    """Batch: odometry ``(N,)`` times and ``(N, 3)`` poses interpolated at ``(M,)`` query times → ``(M, 3)``.

    ``odom_t`` must be non-decreasing. Queries outside the odometry span hold the nearest end.
    """
    ts = np.asarray(odom_t, dtype=float).ravel()
    ps = np.asarray(odom_poses, dtype=float).reshape(-1, 3)
    qs = np.asarray(query_t, dtype=float).ravel()
    if ts.size == 0:
        raise ValueError("no odometry to interpolate")
    if ts.size != ps.shape[0]:
        raise ValueError(f"{ts.size} times for {ps.shape[0]} poses")
    out = np.empty((qs.size, 3))
    # Index of the first reading strictly after t: the pair (j-1, j) brackets t.
    j = np.searchsorted(ts, qs, side="right")
    for k, (t, jk) in enumerate(zip(qs.tolist(), j.tolist())):
        if jk == 0:
            out[k] = ps[0]
        elif jk >= ts.size:
            out[k] = ps[-1]
        else:
            out[k] = _interp_pair(ts[jk - 1], ps[jk - 1], ts[jk], ps[jk], t)
    return out


class OdometryInterpolator:
    """Incremental odometry store: ``add`` readings in time order, ask ``pose_at(t)``.

    Keeps every reading (a tour has at most some 10^5 of them), so late queries stay exact.
    """

    def __init__(self) -> None:
        self._t: list[float] = []
        self._p: list[FloatArray] = []

    def __len__(self) -> int:
        return len(self._t)

    def add(self, event: OdometryEvent) -> None:
        """Append one reading; its time must not precede the previous one."""
        if self._t and event.t < self._t[-1]:
            raise ValueError(f"odometry time goes backwards ({event.t!r} < {self._t[-1]!r})")
        self._t.append(float(event.t))
        self._p.append(event.pose)

    def pose_at(self, t: float) -> FloatArray | None:
        """SE(2)-interpolated base pose at ``t``; the latest reading when none follows yet; ``None`` before any."""
        n = len(self._t)
        if n == 0:
            return None
        if t >= self._t[-1]:
            return self._p[-1].copy()
        # The first reading strictly after t (np.searchsorted(side="right")'s index): bisect on the list itself, as
        # searchsorted would first copy the whole list into an array, once per scan over a log of 10^4 readings.
        j = bisect_right(self._t, t)
        if j == 0:
            return self._p[0].copy()
        return _interp_pair(self._t[j - 1], self._p[j - 1], self._t[j], self._p[j], t)

    def follows(self, t: float) -> bool:
        """True once a reading at or after ``t`` has been seen (the pose at ``t`` is final)."""
        return bool(self._t) and self._t[-1] >= t


class ScanPoser:
    """Pairs each scan with its base pose, incrementally: ``push`` events, collect ``(scan, pose)``.

    A scan is released when an odometry reading at or after its time arrives (so its pose is
    interpolated, not extrapolated), or at :meth:`flush`, where it takes the latest reading.
    Scans seen before any odometry wait for the first reading.
    """

    def __init__(self, *, delay_s: float = 0.0) -> None:
        self.odometry = OdometryInterpolator()
        self._pending: deque[ScanEvent] = deque()
        # nodes.odometry_delay_s: a scan's pose is the odometry at its stamp minus this (a laser stamped late
        # against its odometry); 0 reads it at the stamp.
        self.delay_s = float(delay_s)

    def push(self, event: AnyEvent) -> list[tuple[ScanEvent, FloatArray]]:
        """Feed one event; returns the scans whose pose became known, in order."""
        if isinstance(event, OdometryEvent):
            self.odometry.add(event)
            return self._release(final=False)
        if isinstance(event, ScanEvent):
            self._pending.append(event)
            return self._release(final=False)
        return []

    def flush(self) -> list[tuple[ScanEvent, FloatArray]]:
        """End of stream: release every held scan with the latest odometry."""
        return self._release(final=True)

    def _release(self, *, final: bool) -> list[tuple[ScanEvent, FloatArray]]:
        out: list[tuple[ScanEvent, FloatArray]] = []
        while self._pending:
            scan = self._pending[0]
            at = scan.t - self.delay_s if self.delay_s else scan.t
            if not (self.odometry.follows(at) or (final and len(self.odometry))):
                break
            pose = self.odometry.pose_at(at)
            assert pose is not None
            out.append((self._pending.popleft(), pose))
        return out


def posed_scans(events: Iterable[AnyEvent], *, delay_s: float = 0.0) -> Iterator[tuple[ScanEvent, FloatArray]]:
    """Every scan of a time-ordered stream with its interpolated base pose (scans of a tour with no odometry are
    dropped); ``delay_s``: the odometry read that much before each scan's stamp (:class:`ScanPoser`)."""
    poser = ScanPoser(delay_s=delay_s)
    for ev in events:
        yield from poser.push(ev)
    yield from poser.flush()
