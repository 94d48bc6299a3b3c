"""CLI round trip: simulate-route -> communities -> localise; GeoJSON; localisation of route frames."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from mapping.cli import app
from mapping.urban.localisation import LocalisationIndex, localise_images
from mapping.urban.result import CommunityResult

runner = CliRunner()


@pytest.fixture(scope="module")
def cli_route(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("cli") / "route"
    res = runner.invoke(app, ["simulate-route", "--seed", "2", "--out", str(root), "--frames", "180", "--areas", "3",
                              "--width", "160", "--height", "120", "--gnss"])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "label mIoU" in res.output
    return root


def test_round_trip(cli_route: Path, tmp_path: Path) -> None:
    out = tmp_path / "res" / "result.json"
    gj = tmp_path / "res" / "communities.geojson"
    res = runner.invoke(app, ["communities", str(cli_route), "--out", str(out), "--descriptor", "case2",
                              "--similarity", "l2", "--algorithm", "leiden", "--implementation", "igraph",
                              "--graph", "knn", "--seed", "4", "--geojson", str(gj)])  # fmt: skip
    assert res.exit_code == 0, res.output
    doc = json.loads(out.read_text())
    for key in ("communities", "modularity", "algorithm", "implementation", "resolution", "descriptor",
                "similarity", "graph", "seed"):  # fmt: skip
        assert key in doc
    assert (doc["descriptor"], doc["similarity"], doc["graph"]) == ("case2", "l2", "knn")
    assert [e["resolution"] for e in doc["sweep"] if e["chosen"]] == [doc["resolution"]]
    assert (doc["temporal_weight"], doc["resolution_rule"]) == (4.0, "revisit_modularity")
    # A fixed γ is honoured (no sweep in the result) on the plain similarity graph.
    fixed = tmp_path / "fixed" / "result.json"
    assert runner.invoke(app, ["communities", str(cli_route), "--out", str(fixed), "--resolution", "1.0"]).exit_code == 0
    fdoc = json.loads(fixed.read_text())
    assert fdoc["resolution"] == 1.0 and "sweep" not in fdoc and "resolution_rule" not in fdoc
    assert fdoc["temporal_weight"] == 1.0
    assert doc["seed"] in range(4, 9) and len(doc["communities"]) >= 180
    result = CommunityResult.read(out)
    assert result.evaluation is not None and result.evaluation["mean_per_area"] >= 0.9
    geo = json.loads(gj.read_text())
    assert {f["properties"]["community"] for f in geo["features"]} == set(doc["communities"].values())
    lon, lat = geo["features"][0]["geometry"]["coordinates"][0][0]
    assert 24.8 < lon < 25.0 and 41.0 < lat < 41.3  # [lon, lat] order, near the simulated origin
    # Localise two route frames: each lands in its own community.
    frames = [cli_route / "labels" / "000010.png", cli_route / "labels" / "000150.png"]
    loc = runner.invoke(app, ["localise", str(out.parent), *map(str, frames)])
    assert loc.exit_code == 0, loc.output
    lines = [json.loads(x) for x in loc.output.strip().splitlines()]
    assert [x["community"] for x in lines] == [doc["communities"]["000010"], doc["communities"]["000150"]]
    assert all(0.5 < x["confidence"] <= 1.0 for x in lines)


def test_bad_option_and_bad_route(cli_route: Path, tmp_path: Path) -> None:
    res = runner.invoke(app, ["communities", str(cli_route), "--out", str(tmp_path / "r.json"), "--similarity", "cos"])
    assert res.exit_code != 0 and "similarity" in res.output
    res = runner.invoke(app, ["communities", str(cli_route), "--out", str(tmp_path / "r.json"), "--algorithm", "louvain",
                              "--implementation", "leidenalg"])  # fmt: skip
    assert res.exit_code != 0 and "louvain runs with implementation='igraph'" in res.output
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "frames.jsonl").write_text('{"frame": "a", "t": 0, "labels": "labels/a.png"}\n')
    res = runner.invoke(app, ["communities", str(bad), "--out", str(tmp_path / "r.json")])
    assert res.exit_code == 2 and "frames.jsonl:1: labels: file not found: labels/a.png" in res.output


def test_localise_with_disparity(cli_route: Path, tmp_path: Path) -> None:
    from mapping.config import UrbanConfig
    from mapping.urban.pipeline import run_communities
    from mapping.urban.route import read_route

    idx = tmp_path / "r.index.npz"
    res = run_communities(cli_route, settings=UrbanConfig(workers=1), index_out=idx)
    index = LocalisationIndex.load(idx)
    route = read_route(cli_route)
    picks = [5, 60, 120, 170]
    frames = [route.frames[i] for i in picks]
    locs = localise_images(index, [f.labels for f in frames], disparity=[f.disparity for f in frames],  # type: ignore[misc]
                           camera=route.frames[0].camera)  # fmt: skip
    assert [lo.community for lo in locs] == [res.communities[f.name] for f in frames]
    assert np.all([lo.similarity > 0.99 for lo in locs])  # the frame itself is in the index
