"""`semmap simulate`: same seed → byte-identical folder; output reads back through the tour-log door."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from mapping.cli import app
from mapping.io.tour_log import read_tour
from mapping.io.truth import read_truth

runner = CliRunner()


def _run(out: Path, *args: str) -> None:
    res = runner.invoke(app, ["simulate", "--out", str(out), "--rooms", "2", *args])
    assert res.exit_code == 0, res.output


def _bytes(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_same_seed_same_bytes_other_seed_differs(tmp_path: Path) -> None:
    _run(tmp_path / "a", "--seed", "7")
    _run(tmp_path / "b", "--seed", "7")
    _run(tmp_path / "c", "--seed", "8")
    a, b, c = _bytes(tmp_path / "a"), _bytes(tmp_path / "b"), _bytes(tmp_path / "c")
    assert set(a) == {"tour.jsonl", "truth.jsonl", "narration_truth.jsonl", "floor.json", "floor.png", "rooms.png"}
    assert a == b
    assert a["tour.jsonl"] != c["tour.jsonl"]


def test_output_reads_back_as_a_tour(tmp_path: Path) -> None:
    _run(tmp_path / "t", "--seed", "1")
    events = list(read_tour(tmp_path / "t"))
    kinds = {e.type for e in events}
    assert kinds == {"odometry", "scan", "appearance", "utterance"}
    scans = [e for e in events if e.type == "scan"]
    truth = read_truth(tmp_path / "t")
    # One truth line per scan, at the scan's time; the first truth pose is the frame origin.
    assert [r.t for r in truth.records] == [s.t for s in scans]
    first = truth.records[0]
    assert (first.x, first.y, first.theta) == (0.0, 0.0, 0.0)
    floor = json.loads((tmp_path / "t" / "floor.json").read_text())
    by_id = {r["id"]: r for r in floor["rooms"]}
    for r in truth.records:
        assert r.category == by_id[r.region]["category"] and r.label == by_id[r.region]["label"]
    for line in (tmp_path / "t" / "narration_truth.jsonl").read_text().splitlines():
        rec = json.loads(line)
        assert rec["referent"] in by_id and all(x in by_id for x in rec["landmarks"])


def test_bad_floor_names_the_problem(tmp_path: Path) -> None:
    res = runner.invoke(app, ["simulate", "--out", str(tmp_path / "x"), "--floor", "ipa:nowhere"])
    assert res.exit_code == 2
    assert "unknown ipa map 'nowhere'" in res.output
    res = runner.invoke(app, ["simulate", "--out", str(tmp_path / "x"), "--floor", "castle"])
    assert res.exit_code == 2
    assert "--floor must be 'generated', 'ipa:NAME' or 'ipa:NAME+furniture', got 'castle'" in res.output


def test_config_file_is_used(tmp_path: Path) -> None:
    cfg = tmp_path / "sim.json"
    cfg.write_text(json.dumps({"simulation": {"beams": 91, "scan_rate_hz": 2.0}}))
    _run(tmp_path / "t", "--config", str(cfg))
    scans = [e for e in read_tour(tmp_path / "t") if e.type == "scan"]
    assert all(s.n_beams == 91 for s in scans)
    assert abs((scans[1].t - scans[0].t) - 0.5) < 1e-9
