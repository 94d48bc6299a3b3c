"""Named config profiles (mapping.config_profiles): ``paper`` is the defaults, ``robust`` is issue 18's ROBUST
``--set`` string, and every command that takes a profile refuses an unknown one by name."""

from __future__ import annotations

import argparse
import json
import re
import shlex
from pathlib import Path

import pytest
from pydantic import ValidationError
from typer.testing import CliRunner

from benchmarks.cli import config_overrides, profile_option
from mapping.cli import app
from mapping.config import SemmapConfig
from mapping.config_profiles import ConfigProfile, resolve_config

#: ROBUST = LEADF + SA + AGREE as the issue-18 notes write it (benchmarks/results/notes/issue18-loops.md).
ROBUST = (
    "--set nodes.scan_odometry=true --set nodes.scan_odometry_slip_deg=1.5 --set nodes.scan_odometry_reverse=true "
    "--set pose_graph.finish_local_radius=5 --set nodes.export_scan_odometry=true --set closures.pcm_chi2=16.3 "
    "--set closures.odometry_sigma_scale=1 --set nodes.odometry_delay_auto=true --set place_recognition.enabled=true "
    "--set place_recognition.submap_nodes=20 --set place_recognition.max_range=15 "
    "--set place_recognition.max_distance=0.6 --set place_recognition.submap_fitness=0.5 "
    "--set place_recognition.submap_tests=chain_ambiguity --set weights.revisit_closures=true "
    "--set closures.finish_graph_chi2=16.3 --set closures.spatial_ambiguity_nodes=30 "
    "--set weights.revisit_agreeing_chi2=16.3"
)
UNKNOWN = "'nosuch' is not a profile (the profiles: paper, robust)"


def _set_items(text: str) -> list[str]:
    words = shlex.split(text)
    assert words[::2] == ["--set"] * (len(words) // 2)
    return words[1::2]


def test_robust_is_the_robust_set_string_field_by_field() -> None:
    from_sets = SemmapConfig().with_overrides(config_overrides(_set_items(ROBUST)))
    assert resolve_config("robust").model_dump() == from_sets.model_dump()
    # The benchmarks' path (speed_tour_hash, slam_relations, ...): --profile robust and no --set.
    assert SemmapConfig().with_overrides(config_overrides([], profile="robust")).model_dump() == from_sets.model_dump()
    assert resolve_config("paper").model_dump() == SemmapConfig().model_dump() != from_sets.model_dump()


def test_set_and_a_config_file_apply_after_the_profile(tmp_path: Path) -> None:
    (tmp_path / "c.yaml").write_text("closures: {pcm_chi2: 9.5}\nparticles: {count: 3}\n")
    cfg = resolve_config("robust", path=tmp_path / "c.yaml", overrides={"closures.spatial_ambiguity_nodes": 10})
    assert (cfg.closures.pcm_chi2, cfg.particles.count, cfg.closures.spatial_ambiguity_nodes) == (9.5, 3, 10)
    assert cfg.place_recognition.submap_tests == "chain_ambiguity"  # the rest of the profile holds
    # An old key given with --set replaces the profile's field under its new name (not "given twice").
    old = SemmapConfig().with_overrides(config_overrides(["topology.closure_pcm_chi2=9.5"], profile="robust"))
    assert old.closures.pcm_chi2 == 9.5 and old.weights.revisit_closures is True


def test_a_profile_naming_no_field_fails_when_it_is_built() -> None:
    with pytest.raises(ValidationError, match=re.escape("no_such_field")):
        ConfigProfile(name="x", summary="", overrides={"closures.no_such_field": 1})
    with pytest.raises(ValidationError, match=re.escape("nosection: not a config section")):
        ConfigProfile(name="x", summary="", overrides={"nosection.pcm_chi2": 1})
    with pytest.raises(ValidationError, match=re.escape("topology.gamma: an old key; a profile names edges.gamma")):
        ConfigProfile(name="x", summary="", overrides={"topology.gamma": 0.3})


def test_an_unknown_profile_is_refused_by_name() -> None:
    ap = argparse.ArgumentParser(prog="bench")
    profile_option(ap)
    assert ap.parse_args(["--profile", "robust"]).profile == "robust"
    with pytest.raises(SystemExit):
        ap.parse_args(["--profile", "nosuch"])
    r = CliRunner().invoke(app, ["map", "tour/", "--profile", "nosuch"])
    assert (r.exit_code, r.stderr) == (2, f"--profile: {UNKNOWN}\n")


def test_semmap_map_maps_with_the_profile_then_set(tmp_path: Path) -> None:
    runner = CliRunner()
    tour = tmp_path / "tour"
    assert runner.invoke(app, ["simulate", "--seed", "3", "--rooms", "1", "--out", str(tour)]).exit_code == 0
    out = tmp_path / "map.json"
    r = runner.invoke(app, ["map", str(tour), "--particles", "2", "--out", str(out), "--profile", "robust",
                            "--set", "closures.spatial_ambiguity_nodes=12"])
    assert r.exit_code == 0, r.output
    recorded = json.loads(out.read_text())["provenance"]["config"]
    expected = resolve_config("robust", overrides={"closures.spatial_ambiguity_nodes": 12}).model_dump(mode="json")
    for resolved in ("odometry_delay_auto", "odometry_delay_s"):  # the auto delay is estimated and recorded as such
        del recorded["nodes"][resolved], expected["nodes"][resolved]
    for section in ("nodes", "closures", "place_recognition", "weights", "pose_graph"):
        assert recorded[section] == expected[section], section
