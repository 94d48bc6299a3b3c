"""Readers on the real public logs in ``shared/data`` (skipped with a reason when absent)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from mapping.cli import app
from mapping.events import ScanEvent
from mapping.io.sources import open_events
from mapping.io.validation import validate

pytestmark = pytest.mark.realdata


def test_validate_mit_csail_clf(shared_data: Path) -> None:
    log = shared_data / "carmen_slam_benchmark" / "logs" / "mit-csail.clf"
    res = CliRunner().invoke(app, ["validate", str(log)])
    assert res.exit_code == 0, res.output
    assert "scan: 1988 (1988 scans of 361 beams)" in res.stdout
    assert "odometry: 1988" in res.stdout  # no ODOM lines: the FLASER odom triple
    rep = validate(log)
    assert rep.duration == pytest.approx(424.0, abs=0.1)
    assert rep.odometry_path_length == pytest.approx(374.0, abs=1.0)


def test_mit_csail_stamps_match_relation_file(shared_data: Path) -> None:
    bench = shared_data / "carmen_slam_benchmark"
    scans = np.array([e.t for e in open_events(bench / "logs" / "mit-csail.clf") if isinstance(e, ScanEvent)])
    rel = np.loadtxt(bench / "relations" / "mit-csail.relations", usecols=(0, 1))
    i = np.clip(np.searchsorted(scans, rel.ravel()), 1, scans.size - 1)
    nearest = np.minimum(np.abs(scans[i] - rel.ravel()), np.abs(scans[i - 1] - rel.ravel()))
    assert nearest.max() < 1e-5


def test_validate_intel_bag(shared_data: Path) -> None:
    rep = validate(shared_data / "carmen_slam_benchmark" / "rosbag" / "intel.sort.bag")
    assert rep.ok, rep.errors
    assert rep.beams == {180: 13631}
    assert rep.counts == {"odometry": 26915, "scan": 13631}
    assert rep.duration == pytest.approx(2691.3, abs=0.5)


def test_fr079_bag_laser_pose(shared_data: Path) -> None:
    bag = shared_data / "carmen_slam_benchmark" / "rosbag" / "fr079.sort.bag"
    scans = [e for e in open_events(bag) if isinstance(e, ScanEvent)]
    assert len(scans) == 4934 and {s.n_beams for s in scans} == {360}
    assert all(s.laser_pose == pytest.approx((0.04, 0.0, 0.0)) for s in scans)


def test_fr_clinic_bag_two_beam_counts(shared_data: Path) -> None:
    bag = shared_data / "carmen_slam_benchmark" / "rosbag" / "fr-clinic_robotlaser.sort.bag"
    rep = validate(bag)
    assert rep.ok and rep.beams == {180: 5169, 181: 1748}
    assert any("angle_max inconsistent" in w for w in rep.warnings)


def test_radish_intel_corrected_with_flaser_poses(shared_data: Path) -> None:
    log = shared_data / "radish_corrected_logs" / "intel-corrected.log.gz"
    res = CliRunner().invoke(app, ["validate", str(log), "--pose-source", "flaser"])
    assert res.exit_code == 0, res.output
    assert "scan: 910 (910 scans of 180 beams)" in res.stdout
    rep = validate(log, pose_source="flaser")
    assert rep.counts == {"odometry": 910, "scan": 910}
    assert rep.odometry_path_length == pytest.approx(500.0, rel=0.05)  # SOURCE.md: corrected path ≈ 500 m
