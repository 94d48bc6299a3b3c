"""The laser-vs-odometry delay estimated from a log alone (:mod:`mapping.odometry_delay`): ray-cast scans of a
robot swinging its heading at up to 63°/s while it drives round a room, stamped ``d`` late against exact wheel
odometry; the estimate recovers ``d`` within 0.02 s, and 0 when the scans are stamped on time; with
``nodes.odometry_delay_auto`` the config is resolved from the whole log, which a mapper fed events refuses."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import SemmapConfig
from mapping.events import OdometryEvent, ScanEvent
from mapping.odometry_delay import estimate_delay, with_estimated_delay
from mapping.semantic_graph import SemanticGraphMapper


def _truth(t: float) -> np.ndarray:
    """The true pose at ``t``: once round a circle of radius 1.2 m in 21 s, the heading swinging ±23° at 2 rad/s."""
    a = 0.3 * t
    return np.array([4.0 + 1.2 * np.cos(a), 3.0 + 1.2 * np.sin(a), a + np.pi / 2 + 0.4 * np.sin(2.0 * t)])


def _log(room, rng, delay_s: float) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Scans at 10 Hz taken at ``t`` and stamped ``t + delay_s``, each with the (exact) odometry at its stamp."""
    out = []
    for k in range(200):
        t = 0.1 * k
        out.append((t + delay_s, room.cast(_truth(t), rng=rng), _truth(t + delay_s)))
    return out


@pytest.mark.parametrize("delay_s", [0.0, 0.08])
def test_the_estimate_recovers_an_injected_scan_delay(room, rng, delay_s):
    est = estimate_delay(_log(room, rng, delay_s))
    assert est.matches > 50
    assert abs(est.delay_s - delay_s) <= 0.02, (est.delay_s, est.scores_deg)


def _events(room, rng, delay_s: float) -> list:
    """The same log as events: odometry at 20 Hz, each scan's 181 ranges over 180° stamped ``delay_s`` late."""
    events: list = [OdometryEvent(t=0.05 * k, x=p[0], y=p[1], theta=p[2])
                    for k in range(420) for p in [_truth(0.05 * k)]]
    for k in range(200):
        pts = room.cast(_truth(0.1 * k), rng=rng)
        assert len(pts) == 181  # a closed room: every beam returns
        events.append(ScanEvent(t=0.1 * k + delay_s, angle_min=-np.pi / 2, angle_increment=np.pi / 180,
                                range_min=0.0, range_max=10.0, ranges=np.hypot(pts[:, 0], pts[:, 1])))
    return sorted(events, key=lambda e: e.t)


def test_auto_delay_is_resolved_from_the_whole_log_and_refused_by_a_streaming_mapper(room, rng):
    auto = SemmapConfig().with_overrides({"nodes.odometry_delay_auto": True})
    resolved = with_estimated_delay(auto, _events(room, rng, 0.08))
    assert not resolved.nodes.odometry_delay_auto
    assert abs(resolved.nodes.odometry_delay_s - 0.08) <= 0.02
    with pytest.raises(ValueError, match="nodes.odometry_delay_auto needs the whole log first"):
        SemanticGraphMapper(auto)


def test_a_pass_that_finds_the_delay_it_started_from_ends_the_passes(room, rng):
    """Scans stamped on time: the first pass finds 0 s, the guess it started from, so the second pass (which would
    register the same scans with the same guesses) is not run, and the estimate is the one-pass estimate."""
    scans = _log(room, rng, 0.0)
    est = estimate_delay(scans, passes=2)
    assert est.delay_s == 0.0 and est.passes == 1
    assert est == estimate_delay(scans, passes=1)
