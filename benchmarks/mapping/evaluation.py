"""Benchmark of the evaluation module: speed of the §V map metrics on large synthetic maps, and the
raw-odometry baseline of the Kümmerle et al. 2009 relations metric on every Freiburg dataset we have.

Run: ``python -m benchmarks.mapping.evaluation`` (writes ``benchmarks/results/evaluation.json``
and ``.md``). Real data is read from ``$SEMMAP_DATA`` or ``../shared/data``; missing datasets are skipped.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from benchmarks.data import data_root
from benchmarks.provenance import write_results
from mapping.evaluation import evaluate_map, read_relations, relations_error
from mapping.io.truth import Truth, TruthRecord
from mapping.io.tum import Trajectory
from mapping.semantic_map import SCHEMA, SemanticMap

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "benchmarks" / "results"
CATS = ("conference_room", "elevator_lobby", "hallway", "lab", "lounge", "office")


def synthetic(n_nodes: int, rng: np.random.Generator) -> tuple[SemanticMap, Truth]:
    """A random walk on a 4 m room grid, revisiting rooms; the map is the truth with 20 % of nodes moved."""
    steps = rng.normal(size=(n_nodes, 2))
    steps /= np.linalg.norm(steps, axis=1, keepdims=True)
    xy = np.cumsum(steps, axis=0) % 40.0  # a 40 m square floor, wrapped
    rooms = (xy // 4.0).astype(int)
    names = [f"R{a}_{b}" for a, b in rooms]
    cat_of = {g: CATS[hash(g) % 6] for g in set(names)}
    recs = [
        TruthRecord(t=float(k), x=x, y=y, theta=0.0, region=g, category=cat_of[g])
        for k, ((x, y), g) in enumerate(zip(xy, names, strict=False))
    ]
    ids = {g: k for k, g in enumerate(sorted(set(names)))}
    assign = np.array([ids[g] for g in names])
    moved = rng.random(n_nodes) < 0.2
    assign[moved] = rng.integers(0, len(ids), moved.sum())
    used = sorted(set(assign.tolist()))
    edges = sorted({(min(a, b), max(a, b)) for a, b in zip(assign, assign[1:], strict=False) if a != b})
    doc = {
        "schema": SCHEMA,
        "provenance": {"version": "bench", "seed": 0, "particles": 1, "config": {}, "input": "sha256:" + "0" * 64},
        "nodes": [
            {"id": k, "t": float(k), "pose": [float(x), float(y), 0.0], "region": int(a)}
            for k, ((x, y), a) in enumerate(zip(xy, assign, strict=False))
        ],
        "regions": [
            {
                "id": g,
                "nodes": np.flatnonzero(assign == g).tolist(),
                "category": {c: (0.5 if i == g % 6 else 0.1) for i, c in enumerate(CATS)},
                "labels": {"x": 1.0},
            }
            for g in used
        ],
        "region_edges": [[int(a), int(b)] for a, b in edges],
        "particles": [{"id": 0, "weight": 1.0, "log_weight": 0.0, "regions": len(used)}],
    }
    return SemanticMap.model_validate(doc), Truth(recs)


def bench_map_metrics() -> list[dict]:
    rows = []
    for n in (500, 2000, 8000):
        m, truth = synthetic(n, np.random.default_rng(n))
        t0 = time.perf_counter()
        r = evaluate_map(m, truth)
        dt = time.perf_counter() - t0
        t0 = time.perf_counter()
        SemanticMap.from_json(m.to_json())
        rt = time.perf_counter() - t0
        rows.append(
            {
                "nodes": n,
                "close_pairs": r.topology.close_pairs,
                "evaluate_s": round(dt, 4),
                "json_round_trip_s": round(rt, 4),
                "S_c": r.topology.compactness,
                "ceiling_S_c": r.ceiling.compactness,
                "topological_error": r.topology.topological_error,
            }
        )
    return rows


def scan_trajectory(events) -> Trajectory:  # type: ignore[no-untyped-def]
    """Raw odometry at every scan stamp (the tour contract's scan base pose): an uncorrected mapper's output."""
    from mapping.odometry import posed_scans

    rows = [(scan.t, *pose) for scan, pose in posed_scans(events)]
    a = np.array(rows)
    return Trajectory(a[:, 0], a[:, 1:])


def bench_relations(data: Path) -> list[dict]:
    base = data / "carmen_slam_benchmark"
    jobs = [("mit-csail", base / "logs" / "mit-csail.clf")] + [
        (name, base / "rosbag" / f"{bag}.sort.bag")
        for name, bag in (
            ("aces", "aces"),
            ("intel", "intel"),
            ("fr079", "fr079"),
            ("fr-clinic", "fr-clinic_robotlaser"),
        )
    ]
    rows = []
    for name, src in jobs:
        rel_path = base / "relations" / f"{name}.relations"
        if not src.exists() or not rel_path.exists():
            continue
        from mapping.io.sources import open_events

        t0 = time.perf_counter()
        traj = scan_trajectory(open_events(src))
        t_read = time.perf_counter() - t0
        t0 = time.perf_counter()
        r = relations_error(traj, read_relations(rel_path))
        rows.append(
            {
                "dataset": name,
                "relations": r.relations,
                "used": r.used,
                "missing": r.missing,
                "interpolated": r.interpolated,
                "trans_mean_m": r.translation_m.mean,
                "trans_std_m": r.translation_m.std,
                "trans_max_m": r.translation_m.max,
                "rot_mean_deg": r.rotation_deg.mean,
                "rot_std_deg": r.rotation_deg.std,
                "read_s": round(t_read, 3),
                "score_s": round(time.perf_counter() - t0, 4),
            }
        )
    return rows


def main() -> None:
    data = data_root()
    res = {"map_metrics": bench_map_metrics(), "relations_raw_odometry": bench_relations(data) if data.is_dir() else []}
    OUT.mkdir(parents=True, exist_ok=True)
    write_results(OUT / "evaluation.json", res, indent=2)
    lines = [
        "# Evaluation benchmark",
        "",
        "## §V map metrics on synthetic maps",
        "",
        "| nodes | close pairs | evaluate (s) | JSON round trip (s) | S_c | ceiling S_c | topo error |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in res["map_metrics"]:
        lines.append(
            f"| {r['nodes']} | {r['close_pairs']} | {r['evaluate_s']} | {r['json_round_trip_s']} | "
            f"{r['S_c']:.3f} | {r['ceiling_S_c']:.3f} | {r['topological_error']:.3f} |"
        )
    lines += [
        "",
        "## Relations error of the RAW odometry (Kümmerle et al. 2009), posed at every scan stamp (mapping.odometry)",
        "",
        "| dataset | relations | used | missing | interpolated | trans mean ± std (m) | trans max (m) "
        "| rot mean ± std (deg) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in res["relations_raw_odometry"]:
        lines.append(
            f"| {r['dataset']} | {r['relations']} | {r['used']} | {r['missing']} | {r['interpolated']} | "
            f"{r['trans_mean_m']:.3f} ± {r['trans_std_m']:.3f} | {r['trans_max_m']:.3f} | "
            f"{r['rot_mean_deg']:.2f} ± {r['rot_std_deg']:.2f} |"
        )
    write_results(OUT / "evaluation.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    # No options: --help prints what the benchmark does and writes.
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
