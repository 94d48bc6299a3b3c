"""Batch mapping of simulated tours on Dask distributed: 1 vs 2 workers, and a paper calculation.

    python -m benchmarks.mapping.batch [--tours 32] [--rooms 2] [--ray-python /path/to/python]

Writes benchmarks/results/batch_mapping.{json,md}. The per-tour cost is the mean worker-side wall
time of one ``map_one`` task (map + export + write), measured here; the 16-node figure assumes
each node runs as many workers as it has cores and adds the measured engine start-up once.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import time
from pathlib import Path

import numpy as np

from benchmarks.provenance import write_results
from mapping.batch import engine_client, map_batch, tour_inputs
from mapping.config import DistributedConfig, SimulationConfig

ROOT = Path(__file__).resolve().parents[2]

RESULTS = ROOT / "benchmarks" / "results"

RAY_PROBE = """
import time; t = time.perf_counter()
import ray
t1 = time.perf_counter()
ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1", log_to_driver=False)
ray.get([ray.remote(lambda x: x + 1).remote(i) for i in range(2)])
print(t1 - t, time.perf_counter() - t1)
ray.shutdown()
"""


def make_tours(root: Path, n: int, rooms: int) -> Path:
    from mapping.simulation.generated_floor import generated_floor
    from mapping.simulation.simulator import simulate_tour

    for i in range(n):
        out = root / f"tour_{i:03d}"
        if not (out / "tour.jsonl").is_file():
            tour = simulate_tour(generated_floor(seed=100 + i), config=SimulationConfig(tour_rooms=rooms),
                                 rng=np.random.default_rng(100 + i))  # fmt: skip
            tour.write(out)
    return root


def run(inputs: list[Path], out: Path, workers: int) -> dict[str, float]:
    load_before = os.getloadavg()[0]
    t0 = time.perf_counter()
    with engine_client(DistributedConfig(workers=workers)) as client:
        t1 = time.perf_counter()
        res = map_batch(inputs, out, client=client)
        t2 = time.perf_counter()
    assert all(r.error is None for r in res), [r.error for r in res if r.error]
    return {"workers": workers, "startup_s": round(t1 - t0, 2), "map_s": round(t2 - t1, 2),
            "total_s": round(time.perf_counter() - t0, 2), "per_tour_s": round(float(np.mean([r.seconds for r in res])), 3),
            "nodes": int(sum(r.nodes for r in res)),
            "load_1min_before_after": [round(load_before, 2), round(os.getloadavg()[0], 2)]}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tours", type=int, default=32)
    ap.add_argument("--rooms", type=int, default=2)
    ap.add_argument("--cache", type=Path, default=Path("/tmp/semmap-batch-tours"))
    ap.add_argument("--ray-python", type=str, default=None, help="an interpreter with ray installed (not a dependency)")
    args = ap.parse_args()
    inputs = tour_inputs([make_tours(args.cache, args.tours, args.rooms)])[: args.tours]
    one = run(inputs, args.cache.parent / "semmap-batch-maps-1", 1)
    two = run(inputs, args.cache.parent / "semmap-batch-maps-2", 2)
    same = all((args.cache.parent / "semmap-batch-maps-1" / f"{p.name}.json").read_text()
               == (args.cache.parent / "semmap-batch-maps-2" / f"{p.name}.json").read_text() for p in inputs)  # fmt: skip
    # Paper calculation: 10,000 tours on 16 nodes of `cores` workers, per-tour cost as measured on 1 worker.
    cores = os.cpu_count() or 2
    per_tour = one["map_s"] / len(inputs)
    efficiency = (one["map_s"] / two["map_s"]) / 2
    paper = {"tours": 10_000, "nodes": 16, "workers_per_node": cores, "per_tour_s": round(per_tour, 3),
             "parallel_efficiency": round(efficiency, 3),
             "estimate_s": round(10_000 * per_tour / (16 * cores * efficiency) + two["startup_s"], 1)}  # fmt: skip
    ray = None
    if args.ray_python:
        out = subprocess.run([args.ray_python, "-c", RAY_PROBE], capture_output=True, text=True, check=True)
        imp, init = map(float, out.stdout.split()[-2:])
        ray = {"import_s": round(imp, 2), "init_and_first_tasks_s": round(init, 2)}
    result = {"tours": len(inputs), "rooms": args.rooms, "one_worker": one, "two_workers": two,
              "speedup_2_vs_1": round(one["map_s"] / two["map_s"], 2), "identical_maps": same,
              "paper_16_nodes": paper, "ray_startup": ray, "machine_cores": cores}  # fmt: skip
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_results(RESULTS / "batch_mapping.json", result, indent=2)
    md = [
        f"# Batch mapping, {len(inputs)} simulated tours ({args.rooms} rooms, 10 particles), Dask LocalCluster",
        "",
        "| workers | engine start (s) | mapping (s) | per tour on a worker (s) | machine load before/after |",
        "|---|---|---|---|---|",
        *(f"| {r['workers']} | {r['startup_s']} | {r['map_s']} | {r['per_tour_s']} | {r['load_1min_before_after']} |"
          for r in (one, two)),
        "",
        f"Speed-up 2 vs 1 worker: **{result['speedup_2_vs_1']}x** on {cores} cores; maps identical: {same}.",
        "",
        f"Paper calculation: 10,000 tours x {paper['per_tour_s']} s / (16 nodes x {cores} workers x "
        f"{paper['parallel_efficiency']} efficiency) + start-up = **{paper['estimate_s']} s "
        f"({paper['estimate_s'] / 60:.1f} min)**.",
    ]
    if ray:
        md += ["", f"Ray 2.x for comparison: import {ray['import_s']} s, init + first tasks {ray['init_and_first_tasks_s']} s."]
    write_results(RESULTS / "batch_mapping.md", "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
