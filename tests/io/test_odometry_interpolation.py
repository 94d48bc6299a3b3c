"""SE(2) interpolation of odometry at scan times: geodesic exactness, incremental == batch, end holds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mapping.events import OdometryEvent, ScanEvent, UtteranceEvent
from mapping.geometry import compose, exp_map
from mapping.odometry import OdometryInterpolator, ScanPoser, posed_scans, poses_at


def _scan(t: float) -> ScanEvent:
    return ScanEvent(t=t, angle_min=0.0, angle_increment=0.1, range_min=0.0, range_max=5.0, ranges=[1.0])


def _constant_twist(ts: np.ndarray, twist: np.ndarray, start: np.ndarray) -> np.ndarray:
    return np.array([compose(start, exp_map(twist * t)) for t in ts])


def test_constant_twist_motion_is_reproduced_exactly_between_readings() -> None:
    # A robot on a circle arc: the SE(2) geodesic is the arc, so interpolation is exact (a
    # straight-line blend of x, y would cut the chord instead).
    twist, start = np.array([1.0, 0.0, 0.8]), np.array([2.0, -1.0, 0.3])
    odom_t = np.arange(0.0, 5.0, 0.5)
    query = np.array([0.1, 0.25, 1.7, 3.33, 4.49])
    got = poses_at(odom_t, _constant_twist(odom_t, twist, start), query)
    np.testing.assert_allclose(got, _constant_twist(query, twist, start), atol=1e-12)
    chord_mid = 0.5 * (_constant_twist(np.array([0.0]), twist, start) + _constant_twist(np.array([0.5]), twist, start))
    assert np.linalg.norm(got[1, :2] - chord_mid[0, :2]) > 1e-3


def test_ends_hold_and_equal_times_take_the_later_reading() -> None:
    ts = np.array([1.0, 2.0, 2.0, 3.0])
    ps = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [2, 1, 0]], dtype=float)
    got = poses_at(ts, ps, [0.0, 2.0, 10.0])
    np.testing.assert_allclose(got, [[0, 0, 0], [1, 1, 0], [2, 1, 0]])
    with pytest.raises(ValueError, match="no odometry to interpolate"):
        poses_at([], np.zeros((0, 3)), [1.0])


def test_incremental_pose_at_uses_latest_when_none_follows() -> None:
    odo = OdometryInterpolator()
    assert odo.pose_at(1.0) is None
    odo.add(OdometryEvent(t=1.0, x=0, y=0, theta=0))
    odo.add(OdometryEvent(t=2.0, x=1, y=0, theta=0))
    assert odo.pose_at(5.0).tolist() == [1.0, 0.0, 0.0]
    assert odo.pose_at(1.5).tolist() == pytest.approx([0.5, 0.0, 0.0])
    assert odo.follows(2.0) and not odo.follows(2.1)
    with pytest.raises(ValueError, match=r"odometry time goes backwards \(1.5 < 2.0\)"):
        odo.add(OdometryEvent(t=1.5, x=0, y=0, theta=0))


def test_scan_poser_waits_for_following_odometry_and_flushes_at_end() -> None:
    poser = ScanPoser()
    assert poser.push(_scan(0.5)) == []  # no odometry yet: held
    released = poser.push(OdometryEvent(t=1.0, x=1, y=0, theta=0))
    assert [(s.t, p.tolist()) for s, p in released] == [(0.5, [1.0, 0.0, 0.0])]  # holds the first reading
    assert poser.push(_scan(1.5)) == []
    assert poser.push(UtteranceEvent(t=1.6, text="kitchen")) == []
    out = poser.push(OdometryEvent(t=2.0, x=2, y=0, theta=math.pi / 2))
    assert len(out) == 1 and out[0][0].t == 1.5
    assert poser.push(_scan(2.5)) == []
    (last,) = poser.flush()
    assert last[1].tolist() == [2.0, 0.0, math.pi / 2]


def test_a_delayed_poser_reads_the_odometry_before_the_scan_stamp() -> None:
    """``nodes.odometry_delay_s`` (MIT CSAIL's laser is stamped about 0.12 s late against its odometry): the scan's
    pose is the odometry at its stamp minus the delay, and the scan is released once that time is covered."""
    events = [OdometryEvent(t=1.0, x=0, y=0, theta=0), _scan(1.5), OdometryEvent(t=1.6, x=3, y=0, theta=0),
              OdometryEvent(t=2.0, x=4, y=0, theta=0)]
    (plain,) = list(posed_scans(events))
    (delayed,) = list(posed_scans(events, delay_s=0.3))
    np.testing.assert_allclose(plain[1], [2.5, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(delayed[1], [1.0, 0.0, 0.0], atol=1e-12)  # the odometry at t = 1.2
    poser = ScanPoser(delay_s=0.3)
    poser.push(OdometryEvent(t=1.0, x=0, y=0, theta=0))
    assert len(poser.push(_scan(1.3))) == 1  # t − delay = 1.0 is covered: released before the next reading

@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(0.01, 1.0), min_size=2, max_size=15),
    st.lists(st.floats(0.0, 12.0), min_size=1, max_size=20),
    st.integers(0, 2**31 - 1),
)
def test_incremental_equals_batch(steps: list[float], scan_ts: list[float], seed: int) -> None:
    rng = np.random.default_rng(seed)
    odom_t = np.cumsum(steps)
    poses = np.cumsum(rng.normal(0, 0.3, size=(len(steps), 3)), axis=0)
    poses[:, 2] = (poses[:, 2] + np.pi) % (2 * np.pi) - np.pi
    events: list[OdometryEvent | ScanEvent] = [OdometryEvent(t=t, x=p[0], y=p[1], theta=p[2]) for t, p in zip(odom_t, poses)]
    events += [_scan(t) for t in scan_ts]
    events.sort(key=lambda e: (e.t, e.type != "odometry"))
    streamed = list(posed_scans(events))
    scan_order = [e.t for e in events if isinstance(e, ScanEvent)]
    assert [s.t for s, _ in streamed] == scan_order
    batch = poses_at(odom_t, poses, scan_order)
    np.testing.assert_allclose(np.array([p for _, p in streamed]), batch, atol=1e-12)


def test_incremental_lookup_picks_the_batch_bracket_bit_for_bit_at_ties_and_exact_stamps() -> None:
    """pose_at's bracket (a bisection of its readings) is np.searchsorted(side="right")'s: queries at a reading's own
    time, between repeated times, before the first and after the last give poses_at's poses to the bit."""
    rng = np.random.default_rng(3)
    odom_t = np.repeat(np.cumsum(rng.uniform(0.01, 0.2, size=60)), rng.integers(1, 3, size=60))
    poses = np.cumsum(rng.normal(0, 0.2, size=(len(odom_t), 3)), axis=0)
    interp = OdometryInterpolator()
    for t, p in zip(odom_t, poses):
        interp.add(OdometryEvent(t=float(t), x=p[0], y=p[1], theta=p[2]))
    queries = np.concatenate([odom_t, odom_t[:-1] + np.diff(odom_t) / 3, [odom_t[0] - 1.0, odom_t[-1] + 1.0]])
    got = np.array([interp.pose_at(float(q)) for q in queries])
    np.testing.assert_array_equal(got, poses_at(odom_t, poses, queries))
