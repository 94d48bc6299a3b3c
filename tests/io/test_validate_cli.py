"""``semmap validate``: summary on good input, every bad record on stderr and exit 1 on bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image
from typer.testing import CliRunner

from mapping.cli import app
from mapping.events import OdometryEvent, ScanEvent, UtteranceEvent
from mapping.io.tour_writer import write_tour
from mapping.io.validation import beam_summary, validate


def _good_tour(tmp_path: Path) -> Path:
    events = [OdometryEvent(t=0.0, x=0.0, y=0.0, theta=0.0)]
    for i in range(1, 5):
        events.append(OdometryEvent(t=float(i), x=3.0 * i, y=4.0 * i, theta=0.0))  # 5 m per step
        n = 181 if i % 2 else 361
        events.append(ScanEvent(t=i + 0.5, angle_min=-1.5, angle_increment=3.0 / (n - 1), range_min=0.0,
                                range_max=10.0, ranges=np.full(n, 2.0)))  # fmt: skip
    events.append(UtteranceEvent(t=6.0, text="this is the kitchen"))
    return write_tour(tmp_path / "tour", events)


def test_validate_report_counts(tmp_path: Path) -> None:
    rep = validate(_good_tour(tmp_path))
    assert rep.ok and rep.kind == "tour"
    assert rep.counts == {"odometry": 5, "scan": 4, "utterance": 1}
    assert rep.beams == {181: 2, 361: 2}
    assert rep.duration == 6.0 and rep.odometry_path_length == 20.0


def test_beam_summary_wording() -> None:
    assert beam_summary({361: 1988}) == "1988 scans of 361 beams"
    assert beam_summary({180: 5169, 181: 1748}) == "5169 scans of 180 beams, 1748 scans of 181 beams"
    assert beam_summary({90: 1}) == "1 scan of 90 beams"


def test_cli_good_tour_text_and_json(tmp_path: Path) -> None:
    tour = _good_tour(tmp_path)
    runner = CliRunner()
    res = runner.invoke(app, ["validate", str(tour)])
    assert res.exit_code == 0, res.output
    assert "scan: 4 (2 scans of 181 beams, 2 scans of 361 beams)" in res.stdout
    assert "odometry path length: 20.0 m" in res.stdout and "duration: 6.0 s" in res.stdout
    res_j = runner.invoke(app, ["validate", str(tour), "--json"])
    data = json.loads(res_j.stdout)
    assert data["counts"]["scan"] == 4 and data["errors"] == [] and data["beams"] == {"181": 2, "361": 2}


def test_cli_bad_tour_lists_every_bad_record_on_stderr(tmp_path: Path) -> None:
    folder = tmp_path / "bad"
    (folder / "images").mkdir(parents=True)
    (folder / "images" / "broken.png").write_bytes(b"not an image")
    Image.fromarray(np.zeros((2, 2), dtype=np.uint8)).save(folder / "images" / "fine.png")
    (folder / "tour.jsonl").write_text(
        '{"t":0,"type":"odometry","x":0,"y":0,"theta":0}\n'
        '{"t":1,"type":"odometry","x":0,"y":0}\n'
        "not json\n"
        '{"t":2,"type":"image","file":"images/broken.png"}\n'
        '{"t":3,"type":"image","file":"images/fine.png"}\n'
        '{"t":4,"type":"teleport","where":"lab"}\n'
        '{"t":2.5,"type":"utterance","text":"back in time"}\n'
    )
    res = CliRunner().invoke(app, ["validate", str(folder)])
    assert res.exit_code == 1
    f = folder / "tour.jsonl"
    assert res.stderr.splitlines() == [
        f"{f}:2: theta: missing",
        f"{f}:3: not valid JSON (Expecting value at column 1)",
        f"{f}:4: file: images/broken.png does not decode as an image (cannot identify image file)",
        f"{f}:7: t: time goes backwards (2.5 < 3.0 at line 5)",
    ]
    assert "image: 1" in res.stdout and "odometry: 1" in res.stdout
    assert "skipped 1 line of unknown type 'teleport'" in res.stdout
    assert "4 bad records" in res.stdout


def test_cli_missing_path_and_bad_pose_source(tmp_path: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(app, ["validate", str(tmp_path / "nope")])
    assert res.exit_code == 1 and res.stderr.strip() == f"{tmp_path / 'nope'}: does not exist"
    res2 = runner.invoke(app, ["validate", str(tmp_path), "--pose-source", "gps"])
    assert res2.exit_code == 2 and "must be 'odom' or 'flaser'" in res2.output
