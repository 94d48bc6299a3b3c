"""The laser-vs-odometry delay estimated from a log alone (:mod:`mapping.odometry_delay`): ray-cast scans of a
robot swinging its heading at up to 63°/s while it drives round a room, stamped ``d`` late against exact wheel
odometry; the estimate recovers ``d`` within 0.02 s, and 0 when the scans are stamped on time."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.odometry_delay import estimate_delay


def _truth(t: float) -> np.ndarray:
    """The true pose at time ``t``: once round a circle of radius 1.2 m in 21 s, the heading swinging ±23° at 2 rad/s."""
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
