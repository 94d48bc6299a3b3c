"""The README's command-line examples run as written (on a small simulated tour)."""

from __future__ import annotations

import json
import re
from pathlib import Path

from typer.testing import CliRunner

from mapping.cli import app
from mapping.semantic_map import read_map

README = Path(__file__).resolve().parents[1] / "README.md"


def test_every_command_in_the_readme_exists() -> None:
    text = README.read_text()
    blocks = "\n".join(re.findall(r"```bash\n(.*?)```", text, flags=re.S))
    named = set(re.findall(r"^semmap ([a-z-]+)", blocks, flags=re.M))
    assert {"simulate", "validate", "map", "evaluate", "communities", "serve"} <= named
    registered = {c.name for c in app.registered_commands}
    missing = named - registered
    assert not missing, f"README names commands the CLI lacks: {sorted(missing)}"


def test_simulate_validate_map_evaluate_chain(tmp_path: Path) -> None:
    runner = CliRunner()
    tour = tmp_path / "tour"
    r = runner.invoke(app, ["simulate", "--seed", "3", "--rooms", "3", "--out", str(tour)])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["validate", str(tour), "--json"])
    assert r.exit_code == 0, r.output
    report = json.loads(r.stdout)
    assert report["errors"] == [] and report["counts"]["scan"] > 0
    out = tmp_path / "map.json"
    traj = tmp_path / "traj.tum"
    r = runner.invoke(
        app, ["map", str(tour), "--particles", "3", "--out", str(out), "--trajectory", str(traj),
              "--grid", str(tmp_path / "grid"), "--g2o", str(tmp_path / "graph.g2o")],
    )
    assert r.exit_code == 0, r.output
    doc = read_map(out)
    assert doc.nodes and doc.regions and len(doc.particles) == 3
    assert (tmp_path / "grid.pgm").read_bytes().startswith(b"P5")
    assert "origin:" in (tmp_path / "grid.yaml").read_text()
    assert (tmp_path / "graph.g2o").read_text().startswith("VERTEX_SE2")
    n_scans = sum(1 for line in (tour / "tour.jsonl").read_text().splitlines() if '"type":"scan"' in line)
    assert len(traj.read_text().splitlines()) == n_scans
    r = runner.invoke(app, ["evaluate", str(out), str(tour), "--json"])
    assert r.exit_code == 0, r.output
    metrics = json.loads(r.stdout)
    assert 0.0 <= metrics["map"]["topology"]["compactness"] <= 1.0
    assert metrics["map"]["nodes"] == len(doc.nodes)


def test_map_reports_bad_input_with_its_location(tmp_path: Path) -> None:
    tour = tmp_path / "bad"
    tour.mkdir()
    (tour / "tour.jsonl").write_text('{"t": 0, "type": "odometry", "x": 0, "y": 0, "theta": 0}\n{"t": 1, "type": "odometry", "x": 0}\n')
    r = CliRunner().invoke(app, ["map", str(tour), "--out", str(tmp_path / "m.json")])
    assert r.exit_code == 1
    assert f"{tour / 'tour.jsonl'}:2: y: missing" in r.output


def test_the_readme_profile_commands_parse_and_name_profiles() -> None:
    """The README's ``--profile`` commands (the real-log quick start) parse as written and name a profile."""
    import shlex

    import typer

    from mapping.config_profiles import profile_names

    blocks = "\n".join(re.findall(r"```bash\n(.*?)```", README.read_text(), flags=re.S))
    lines = [line.split("#")[0] for line in blocks.splitlines() if "--profile" in line]
    assert lines, "the README shows no --profile command"
    group = typer.main.get_command(app)
    for line in lines:
        words = shlex.split(line)
        assert words[0] == "semmap"
        ctx = group.commands[words[1]].make_context(words[1], words[2:])  # type: ignore[attr-defined]
        assert ctx.params["profile"] in profile_names(), line
