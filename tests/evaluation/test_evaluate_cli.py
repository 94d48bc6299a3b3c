"""``semmap evaluate`` and ``semmap export-truth`` end to end on a synthetic tour."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from mapping.cli import app
from mapping.evaluation import relations_from_trajectory
from mapping.geometry import compose
from mapping.io.truth import Truth, read_truth
from mapping.io.tum import Trajectory, read_tum, truth_trajectory, write_tum
from mapping.semantic_map import write_map

runner = CliRunner()


def test_evaluate_map_prints_tables_and_json(tmp_path: Path, tour_dir: Path, truth: Truth, make_oracle) -> None:  # type: ignore[no-untyped-def]
    map_path = write_map(tmp_path / "map.json", make_oracle(truth))
    res = runner.invoke(app, ["evaluate", str(map_path), str(tour_dir)])
    assert res.exit_code == 0, res.output
    assert "compactness S_c" in res.output and "by region type" in res.output and "hallway" in res.output
    res = runner.invoke(app, ["evaluate", str(map_path), str(tour_dir), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)["map"]
    assert out["topology"]["topological_error"] == 0.0
    assert out["segmentation_accuracy"] == 1.0 and out["semantic_accuracy"] == 1.0
    assert out["topology"]["compactness"] == out["ceiling"]["compactness"]


def test_evaluate_trajectory_against_relations_and_truth(tmp_path: Path, tour_dir: Path) -> None:
    truth_traj = truth_trajectory(read_truth(tour_dir))
    est_path = write_tum(tmp_path / "est.tum", Trajectory(truth_traj.t, compose([1.0, 2.0, 0.3], truth_traj.poses)))
    rel = relations_from_trajectory(truth_traj, np.array([[i, i + 3] for i in range(0, len(truth_traj) - 3, 5)]))
    rel_path = tmp_path / "tour.relations"
    rel_path.write_text(
        "".join(
            f"{a:.6f} {b:.6f} {d[0]:.9f} {d[1]:.9f} 0 0 0 {d[2]:.9f}\n"
            for a, b, d in zip(rel.t1, rel.t2, rel.delta, strict=True)
        )
    )
    res = runner.invoke(
        app,
        ["evaluate", "--trajectory", str(est_path), "--relations", str(rel_path), "--truth", str(tour_dir), "--json"],
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["relations"]["used"] == len(rel) and out["relations"]["missing"] == 0
    assert out["relations"]["translation_m"]["max"] < 1e-6
    assert out["trajectory"]["ate"]["translation_m"]["max"] < 1e-6
    res = runner.invoke(app, ["evaluate", "--trajectory", str(est_path), "--relations", str(rel_path)])
    assert res.exit_code == 0 and "Relations error" in res.output


def test_export_truth_command(tmp_path: Path, tour_dir: Path, truth: Truth) -> None:
    out = tmp_path / "truth.tum"
    res = runner.invoke(app, ["export-truth", str(tour_dir), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert len(read_tum(out)) == len(truth)


def test_bad_inputs_exit_with_a_located_message(tmp_path: Path, tour_dir: Path) -> None:
    bad = tmp_path / "map.json"
    bad.write_text('{"schema": "semmap.semantic-map/1"}')
    res = runner.invoke(app, ["evaluate", str(bad), str(tour_dir)])
    assert res.exit_code == 2
    assert f"error: {bad}: provenance: missing" in res.output
    res = runner.invoke(app, ["evaluate"])
    assert res.exit_code != 0 and "nothing to evaluate" in res.output
    res = runner.invoke(app, ["evaluate", "--relations", str(bad)])
    assert res.exit_code != 0 and "--trajectory" in res.output


def test_tour_without_truth_is_named(tmp_path: Path, truth: Truth, make_oracle) -> None:  # type: ignore[no-untyped-def]
    map_path = write_map(tmp_path / "map.json", make_oracle(truth))
    tour = tmp_path / "bare"
    tour.mkdir()
    res = runner.invoke(app, ["evaluate", str(map_path), str(tour)])
    assert res.exit_code == 2
    assert f"error: {tour / 'truth.jsonl'}: does not exist" in res.output
