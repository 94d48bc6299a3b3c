"""§V metrics and ATE/RPE on simulated tours, for reference segmentations that need no mapper:

- ``oracle``: regions = true regions, edges = the tour's true adjacency, one-hot true categories (the ceiling);
- ``fixed-5``: the "old framework" of Walter et al. [11] as the paper describes it — regions of 5 sequential
  nodes, edges only between consecutive regions, uniform categories;
- ``one-region``: every node in one region, uniform categories.

Nodes follow the contract: the first scan after 1 m of odometry travel. ATE/RPE are of the raw odometry at
every scan (what an uncorrected mapper would export). Run:
``python -m benchmarks.mapping.metrics_simulated`` (writes ``benchmarks/results/metrics_simulated.{json,md}``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from benchmarks.provenance import write_results
from mapping.config import SimulationConfig
from mapping.evaluation import evaluate_map, trajectory_error
from mapping.evaluation.node_truth import truth_region_edges
from mapping.io.truth import Truth
from mapping.io.tum import Trajectory, truth_trajectory
from mapping.odometry import posed_scans
from mapping.semantic_map import SCHEMA, SemanticMap
from mapping.simulation.simulator import floor_from_spec, simulate_tour

OUT = Path(__file__).resolve().parents[2] / "benchmarks" / "results"
CATS = ("conference_room", "elevator_lobby", "hallway", "lab", "lounge", "office")
UNIFORM = {c: 1 / 6 for c in CATS}


def make_map(
    t: list[float], poses: np.ndarray, assign: list[int], cats: dict[int, dict[str, float]], edges: set[tuple[int, int]]
) -> SemanticMap:
    used = sorted(set(assign))
    return SemanticMap.model_validate(
        {
            "schema": SCHEMA,
            "provenance": {"version": "bench", "seed": 0, "particles": 1, "config": {}, "input": "sha256:" + "0" * 64},
            "nodes": [
                {"id": k, "t": tk, "pose": p.tolist(), "region": a}
                for k, (tk, p, a) in enumerate(zip(t, poses, assign, strict=False))
            ],
            "regions": [
                {
                    "id": g,
                    "nodes": [k for k, a in enumerate(assign) if a == g],
                    "category": cats[g],
                    "labels": {"unknown": 1.0},
                }
                for g in used
            ],
            "region_edges": sorted({(min(a, b), max(a, b)) for a, b in edges if a != b}),
            "particles": [{"id": 0, "weight": 1.0, "log_weight": 0.0, "regions": len(used)}],
        }
    )


def one_seed(seed: int) -> dict:
    cfg = SimulationConfig()
    tour = simulate_tour(floor_from_spec("generated", seed=seed), config=cfg, rng=np.random.default_rng(seed))
    truth = Truth(tour.truth)
    scans = [(s.t, p) for s, p in posed_scans(tour.events)]
    odo = Trajectory(np.array([s[0] for s in scans]), np.array([s[1] for s in scans]))
    # Nodes: the first scan after 1 m of odometry travel since the last node.
    idx, travelled = [0], 0.0
    for k in range(1, len(odo)):
        travelled += float(np.hypot(*(odo.poses[k, :2] - odo.poses[k - 1, :2])))
        if travelled >= 1.0:
            idx.append(k)
            travelled = 0.0
    t = odo.t[idx].tolist()
    poses = odo.poses[idx]
    true = [truth.at(tk) for tk in t]
    names = sorted({r.region for r in true})
    ids = {g: k for k, g in enumerate(names)}
    cat_of = {ids[r.region]: r.category for r in true}
    oracle = make_map(
        t,
        poses,
        [ids[r.region] for r in true],
        {g: {c: float(c == cat_of[g]) for c in CATS} for g in ids.values()},
        {(ids[a], ids[b]) for a, b in truth_region_edges(truth) if a in ids and b in ids},
    )
    fixed = [k // 5 for k in range(len(t))]
    fixed_map = make_map(t, poses, fixed, {g: UNIFORM for g in set(fixed)}, {(g, g + 1) for g in range(max(fixed))})
    single = make_map(t, poses, [0] * len(t), {0: UNIFORM}, set())
    row: dict = {"seed": seed, "nodes": len(t), "true_regions": len(names), "scans": len(odo)}
    for name, m in (("oracle", oracle), ("fixed-5", fixed_map), ("one-region", single)):
        t0 = time.perf_counter()
        r = evaluate_map(m, truth)
        row[name] = {
            "S_c": r.topology.compactness,
            "topological_error": r.topology.topological_error,
            "segmentation": r.segmentation_accuracy,
            "semantic": r.semantic_accuracy,
            "close_pairs": r.topology.close_pairs,
            "seconds": round(time.perf_counter() - t0, 4),
        }
    row["ceiling_S_c"] = r.ceiling.compactness
    e = trajectory_error(odo, truth_trajectory(truth))
    row["raw_odometry"] = {
        "ate_rms_m": e.ate.translation_m.rms,
        "ate_max_m": e.ate.translation_m.max,
        "rpe_1m_trans_rms_m": e.rpe.translation_m.rms,
        "rpe_1m_rot_rms_deg": e.rpe.rotation_deg.rms,
        "matched": e.matched,
        "missing": e.missing,
    }
    return row


def main() -> None:
    rows = [one_seed(s) for s in (0, 1, 2)]
    OUT.mkdir(parents=True, exist_ok=True)
    write_results(OUT / "metrics_simulated.json", rows, indent=2)
    lines = [
        "# §V metrics of reference segmentations on simulated tours (generated floors, default SimulationConfig)",
        "",
        "| seed | nodes | true regions | map | S_c | topo error | segmentation | semantic |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        for name in ("oracle", "fixed-5", "one-region"):
            m = r[name]
            lines.append(
                f"| {r['seed']} | {r['nodes']} | {r['true_regions']} | {name} | {m['S_c']:.3f} | "
                f"{100 * m['topological_error']:.1f} % | {m['segmentation']:.3f} | {m['semantic']:.3f} |"
            )
    lines += [
        "",
        "Raw odometry (posed at every scan) vs truth:",
        "",
        "| seed | scans | ATE rms (m) | ATE max (m) | RPE/1 m trans rms (m) | RPE/1 m rot rms (deg) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        o = r["raw_odometry"]
        lines.append(
            f"| {r['seed']} | {o['matched']} | {o['ate_rms_m']:.3f} | {o['ate_max_m']:.3f} | "
            f"{o['rpe_1m_trans_rms_m']:.4f} | {o['rpe_1m_rot_rms_deg']:.3f} |"
        )
    write_results(OUT / "metrics_simulated.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    # No options: --help prints what the benchmark does and writes.
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
