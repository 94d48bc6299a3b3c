"""The real CamVid route: built in place, read with its own classes.json, clustered without depth."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mapping.config import UrbanConfig
from mapping.urban.camvid import build_camvid_route
from mapping.urban.evaluation import chunking_floor
from mapping.urban.pipeline import run_communities
from mapping.urban.route import read_route


def test_camvid_route_no_depth(shared_data: Path, tmp_path: Path) -> None:
    root = build_camvid_route(shared_data / "camvid_segnet", tmp_path / "camvid")
    route = read_route(root)
    assert len(route.frames) == 701 and route.classes.index("road") == 3 and route.classes.index("sidewalk") == 4
    truth = [route.truth[n] for n in route.names]  # type: ignore[index]
    assert sorted(set(truth)) == [0, 1, 2, 3]
    # The defaults only: a route without depth gets flat-ground centroids ("auto"), default sweep (route edges
    # α = 4, γ by the revisit rule). Measured 0.849 (benchmarks/results/urban_camvid.md, Case 2 flat ground
    # Leiden); far above the consecutive-chunking floor (0.448).
    res = run_communities(root, settings=UrbanConfig(workers=1))
    ev = res.evaluation
    assert ev is not None and res.monocular == "flat_ground" and res.descriptor == "case2"
    assert ev["mean_per_area"] > chunking_floor(truth, 4).mean + 0.3
    assert ev["mean_per_area"] >= 0.84
    assert np.isfinite(res.modularity) and res.n_communities is not None and res.n_communities >= 4
