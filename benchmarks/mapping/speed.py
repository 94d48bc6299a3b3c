"""Speed and memory of the semantic-graph filter on a ~1,000-node simulated tour.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.speed [--particles 1,10,30,100] [--nodes 1000]
        [--relinearize-threshold 0.05] [--match-workers 1] [--out PATH]

For each particle count, in a fresh process (so peak RSS is that run's own): ms per node for all
particles (median over the whole tour and over nodes 50-150 vs 900-1000, the growth check of issue 3)
and peak RSS of the mapper and of its region-match worker (``region_match.workers``: by default
a second process on a two-core machine; ``--match-workers 1`` keeps everything in one). The tour is simulated on the real ipa floor plan office_g (the largest; generated
floors are used when the data is absent) until it has the requested number of nodes. Writes
benchmarks/results/mapping_speed.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.provenance import write_results

ROOT = Path(__file__).resolve().parents[2]


def make_tour(nodes: int):  # type: ignore[no-untyped-def]
    from mapping.config import SimulationConfig
    from mapping.simulation.generated_floor import generated_floor
    from mapping.simulation.ipa_floor import ipa_floor
    from mapping.simulation.simulator import simulate_tour

    try:
        floor = ipa_floor("office_g")
    except Exception:  # noqa: BLE001 - no real data: a generated floor
        floor = generated_floor(seed=7)
    cfg = SimulationConfig(tour_rooms=60, max_tour_length=nodes * 1.25, revisit_fraction=0.4)
    return simulate_tour(floor, config=cfg, rng=np.random.default_rng(0))


def _peak_rss_mb(pid: int) -> float:
    """VmHWM of a live process (Linux; 0 elsewhere). Not ru_maxrss of children: that counts the forked copy of
    the parent before the worker's exec."""
    try:
        with open(f"/proc/{pid}/status") as f:
            kb = next(int(line.split()[1]) for line in f if line.startswith("VmHWM:"))
    except (OSError, StopIteration):
        return 0.0
    return round(kb / 1024, 1)


def run_child(
    particles: int, nodes: int, relinearize_threshold: float | None = None, match_workers: int | None = None
) -> dict[str, object]:
    from mapping.config import ParticleConfig, PoseGraphConfig, RegionMatchConfig, SemmapConfig
    from mapping.filter import match_workers as mw
    from mapping.semantic_graph import SemanticGraphMapper

    tour = make_tour(nodes)
    pose_graph = PoseGraphConfig()
    if relinearize_threshold is not None:
        pose_graph = pose_graph.model_copy(update={"relinearize_threshold": relinearize_threshold})
    cfg = SemmapConfig(
        particles=ParticleConfig(count=particles, seed=0), pose_graph=pose_graph,
        region_match=RegionMatchConfig(workers=match_workers),
    )  # fmt: skip
    mapper = SemanticGraphMapper(cfg)
    per_node: list[float] = []
    last = time.perf_counter()
    start = last
    for ev in tour.events:
        if mapper.push(ev):
            now = time.perf_counter()
            per_node.append(now - last)
            last = now
        if len(mapper.nodes) >= nodes:
            break
    total = time.perf_counter() - start
    worker_rss = max((_peak_rss_mb(pid) for pid in mw.worker_pids()), default=0.0)
    mw.shutdown()
    ms = 1000 * np.array(per_node)
    early = ms[50:150] if len(ms) > 150 else ms
    late = ms[-100:]
    return {
        "particles": particles,
        "relinearize_threshold": pose_graph.relinearize_threshold,
        "nodes": len(mapper.nodes),
        "ms_per_node_median": round(float(np.median(ms)), 2),
        "ms_per_node_mean": round(1000 * total / max(len(ms), 1), 2),
        "ms_per_node_nodes_50_150": round(float(np.median(early)), 2),
        "ms_per_node_last_100": round(float(np.median(late)), 2),
        "growth_last_vs_early": round(float(np.median(late) / np.median(early)), 2),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "worker_peak_rss_mb": worker_rss,
        "processes": mw.resolve_workers(match_workers),
        "remote_matches": mw.STATS["remote_jobs"],
        "regions_ml": len(mapper.ml_particle().topology.members),
        "resamples": mapper.resamples,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--particles", default="1,10,30,100")
    ap.add_argument("--nodes", type=int, default=1000)
    ap.add_argument("--relinearize-threshold", type=float, default=None, help="iSAM2 (default: the config's)")
    ap.add_argument(
        "--match-workers", type=int, default=None,
        help="processes for a round of region matches (default: the config's, the cores up to 2)",
    )
    ap.add_argument("--child", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "mapping_speed"))
    args = ap.parse_args()
    if args.child:
        print(json.dumps(run_child(args.child, args.nodes, args.relinearize_threshold, args.match_workers)))
        return
    rows = []
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    for n in [int(x) for x in args.particles.split(",")]:
        extra = [] if args.relinearize_threshold is None else ["--relinearize-threshold", str(args.relinearize_threshold)]
        extra += [] if args.match_workers is None else ["--match-workers", str(args.match_workers)]
        res = subprocess.run(
            [sys.executable, "-m", "benchmarks.mapping.speed", "--child", str(n), "--nodes", str(args.nodes), *extra],
            capture_output=True, text=True, env=env, check=True, cwd=ROOT,
        )
        row = json.loads(res.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(json.dumps(row), flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_results(out.with_suffix(".json"), rows, indent=1)
    lines = [
        f"# Semantic-graph filter speed, {args.nodes}-node simulated tour (office_g), one thread per process, "
        f"iSAM2 relinearize threshold {rows[0]['relinearize_threshold'] if rows else '-'}",
        "",
        "| particles | processes | nodes | ms/node median | ms/node mean | median nodes 50-150 | median last 100 | growth "
        "| peak RSS MB (worker) | region matches in the worker |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['particles']} | {r['processes']} | {r['nodes']} | {r['ms_per_node_median']} | {r['ms_per_node_mean']} | "
            f"{r['ms_per_node_nodes_50_150']} | {r['ms_per_node_last_100']} | {r['growth_last_vs_early']} | "
            f"{r['peak_rss_mb']} ({r['worker_peak_rss_mb']}) | {r['remote_matches']} |"
        )
    lines += ["", "Goals (issue 3): 10 particles <= 20 ms/node, growth <= 1.5x from node 100 to 1000."]
    write_results(out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
