"""ICP on real MIT CSAIL laser scans against Kümmerle et al.'s ground-truth relations."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import ScanMatchConfig
from mapping.events import OdometryEvent, ScanEvent
from mapping.filter.scan_matching import match_scans, scan_points
from mapping.geometry import between, wrap_angle
from mapping.io.carmen import read_carmen


@pytest.mark.realdata
def test_icp_beats_odometry_on_real_relations(shared_data):
    d = shared_data / "carmen_slam_benchmark"
    scans: dict[float, np.ndarray] = {}
    odo: dict[float, np.ndarray] = {}
    for ev in read_carmen(d / "logs" / "mit-csail.clf"):
        if isinstance(ev, OdometryEvent):
            odo[ev.t] = ev.pose
        elif isinstance(ev, ScanEvent):
            scans[ev.t] = scan_points(ev)
    keys = np.array(sorted(scans))
    rel = np.loadtxt(d / "relations" / "mit-csail.relations")[:250]
    cfg = ScanMatchConfig(correlative="off")
    odo_rot, icp_rot, icp_trans, accepted, local = [], [], [], 0, 0
    for r in rel:
        a, b = (float(keys[np.argmin(np.abs(keys - t))]) for t in r[:2])
        truth = np.array([r[2], r[3], r[7]])
        guess = between(odo[a], odo[b])
        if np.hypot(*(guess[:2] - truth[:2])) > 0.5 or abs(wrap_angle(guess[2] - truth[2])) > np.deg2rad(20):
            continue  # loop closures far outside ICP's reach
        local += 1
        res = match_scans(scans[a], scans[b], initial=guess, config=cfg)
        if not res.converged:
            continue
        accepted += 1
        odo_rot.append(abs(wrap_angle(guess[2] - truth[2])))
        icp_rot.append(abs(wrap_angle(res.pose[2] - truth[2])))
        icp_trans.append(np.hypot(*(res.pose[:2] - truth[:2])))
    assert local > 200
    assert accepted >= 0.9 * local
    assert np.median(icp_rot) < np.deg2rad(0.5)
    assert np.median(icp_rot) < 0.3 * np.median(odo_rot)
    assert np.median(icp_trans) < 0.04 and max(icp_trans) < 0.3
