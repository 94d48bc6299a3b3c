"""End to end on a simulated tour (the real simulator, written to disk): truth export, ATE/RPE of raw
odometry, and an oracle map built from the contract's node rule scoring exactly the ceiling."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mapping.config import SimulationConfig
from mapping.evaluation import evaluate_map_files, trajectory_error
from mapping.evaluation.node_truth import truth_region_edges
from mapping.io.tour_writer import write_tour
from mapping.io.truth import read_truth
from mapping.io.tum import Trajectory, export_truth, read_tum, write_tum
from mapping.odometry import posed_scans
from mapping.semantic_map import SCHEMA, SemanticMap, write_map


@pytest.fixture(scope="module")
def sim_tour(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from mapping.simulation.simulator import floor_from_spec, simulate_tour

    tour = simulate_tour(
        floor_from_spec("generated", seed=5), config=SimulationConfig(tour_rooms=3), rng=np.random.default_rng(5)
    )
    return write_tour(tmp_path_factory.mktemp("sim") / "tour", tour.events, truth=tour.truth)


def _odometry_at_scans(tour: Path) -> Trajectory:
    from mapping.io.tour_log import read_tour

    rows = [(s.t, *p) for s, p in posed_scans(read_tour(tour))]
    a = np.array(rows)
    return Trajectory(a[:, 0], a[:, 1:])


def test_raw_odometry_ate_rpe_on_a_simulated_tour(sim_tour: Path, tmp_path: Path) -> None:
    truth_tum = export_truth(sim_tour, tmp_path / "truth.tum")
    odo_tum = write_tum(tmp_path / "odo.tum", _odometry_at_scans(sim_tour))
    e = trajectory_error(read_tum(odo_tum), read_tum(truth_tum))
    assert e.missing == 0 and e.matched == len(read_truth(sim_tour))
    # Drifting odometry: a real but bounded error (SimulationConfig's 2 %/m noise over < 400 m).
    assert 0.01 < e.ate.translation_m.rms < 10.0
    assert 0.0 < e.rpe.translation_m.rms < 0.2
    # The truth scores itself zero.
    self_err = trajectory_error(read_tum(truth_tum), read_tum(truth_tum))
    assert self_err.ate.translation_m.max < 1e-6 and self_err.rpe.translation_m.max < 1e-6


def test_oracle_map_of_a_simulated_tour_scores_the_ceiling(sim_tour: Path, tmp_path: Path) -> None:
    truth = read_truth(sim_tour)
    odo = _odometry_at_scans(sim_tour)
    idx, travelled = [0], 0.0
    for k in range(1, len(odo)):
        travelled += float(np.hypot(*(odo.poses[k, :2] - odo.poses[k - 1, :2])))
        if travelled >= 1.0:
            idx.append(k)
            travelled = 0.0
    recs = [truth.at(float(odo.t[k])) for k in idx]
    names = sorted({r.region for r in recs})
    ids = {g: i for i, g in enumerate(names)}
    cats = sorted({r.category for r in truth.records})
    cat_of = {ids[r.region]: r.category for r in recs}
    doc = {
        "schema": SCHEMA,
        "provenance": {"version": "t", "seed": 5, "particles": 1, "config": {}, "input": "sha256:" + "0" * 64},
        "nodes": [
            {"id": i, "t": float(odo.t[k]), "pose": odo.poses[k].tolist(), "region": ids[r.region]}
            for i, (k, r) in enumerate(zip(idx, recs, strict=False))
        ],
        "regions": [
            {
                "id": g,
                "nodes": [i for i, r in enumerate(recs) if ids[r.region] == g],
                "category": {c: float(c == cat_of[g]) for c in cats},
                "labels": {"x": 1.0},
            }
            for g in ids.values()
        ],
        "region_edges": sorted(
            {(min(ids[a], ids[b]), max(ids[a], ids[b])) for a, b in truth_region_edges(truth) if a in ids and b in ids}
        ),
        "particles": [{"id": 0, "weight": 1.0, "log_weight": 0.0, "regions": len(ids)}],
    }
    map_path = write_map(tmp_path / "map.json", SemanticMap.model_validate(doc))
    r = evaluate_map_files(map_path, sim_tour)
    assert r.nodes == len(idx) and r.true_regions == len(names)
    assert r.topology == r.ceiling and r.topology.topological_error == 0.0
    assert r.topology.close_pairs > 0 and 0.5 < r.topology.compactness <= 1.0
    assert r.segmentation_accuracy == 1.0 and r.semantic_accuracy == 1.0
