"""Benchmark: one simulated guided tour in each of the 20 ipa_room_segmentation maps, plus generated floors.

Run: ``python -m benchmarks.mapping.simulate_ipa`` (writes ``benchmarks/results/simulate_ipa.md``
and ``.json``). Maps are read from ``$SEMMAP_DATA`` or ``../shared/data``. A map succeeds when the
tour visits at least 3 rooms; the goal is 15 of 20. Times are wall-clock on this machine (shared by
other jobs, so treat them as rough), split into floor loading, planning+driving, ray casting and the
rest of the simulation.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import traceback
from collections import Counter
from pathlib import Path

import numpy as np

from benchmarks.provenance import write_results
from mapping.config import SimulationConfig
from mapping.simulation import IPA_MAPS, generated_floor, ipa_floor, simulate_tour
from mapping.simulation.simulator import simulate_scans

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "benchmarks" / "results"


def run_one(name: str, make, cfg: SimulationConfig, seed: int) -> dict[str, object]:
    row: dict[str, object] = {"map": name}
    try:
        t0 = time.perf_counter()
        floor = make()
        t1 = time.perf_counter()
        tour = simulate_tour(floor, config=cfg, rng=np.random.default_rng(seed))
        t2 = time.perf_counter()
        # Ray casting alone, re-run on the tour's scan poses (the dominant cost).
        poses = tour.trajectory.at([r.t for r in tour.truth])
        t3 = time.perf_counter()
        simulate_scans(floor, poses, config=cfg, rng=np.random.default_rng(0))
        t4 = time.perf_counter()
        visits = len(set(tour.plan.visits))
        row.update(
            ok=visits >= 3,
            rooms=len(floor.rooms),
            categories=dict(sorted(Counter(r.category for r in floor.rooms).items())),
            visits=len(tour.plan.visits),
            distinct_visits=visits,
            length_m=round(tour.length, 1),
            duration_s=round(tour.duration, 1),
            scans=len(tour.truth),
            utterances=len(tour.narration),
            allocentric=sum(n.kind == "allocentric" for n in tour.narration),
            load_s=round(t1 - t0, 2),
            simulate_s=round(t2 - t1, 2),
            raycast_ms_per_scan=round(1000 * (t4 - t3) / max(1, len(poses)), 2),
        )
    except Exception as exc:  # a benchmark reports failures instead of stopping
        row.update(ok=False, error=f"{type(exc).__name__}: {exc}", trace=traceback.format_exc(limit=3))
    return row


def main() -> None:
    cfg = SimulationConfig()
    rows = [run_one(n, lambda n=n: ipa_floor(n), cfg, seed=k) for k, n in enumerate(IPA_MAPS)]
    gen = [run_one(f"generated-{s}", lambda s=s: generated_floor(seed=s), cfg, seed=s) for s in range(5)]
    ok = sum(bool(r["ok"]) for r in rows)
    meta = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "load_average": os.getloadavg(),
        "config": cfg.model_dump(),
        "ipa_succeeded": f"{ok}/{len(rows)}",
    }
    OUT.mkdir(parents=True, exist_ok=True)
    write_results(OUT / "simulate_ipa.json", {"meta": meta, "ipa": rows, "generated": gen}, indent=1)
    lines = [
        "# Simulated guided tours on the 20 ipa maps (`benchmarks/mapping/simulate_ipa.py`)",
        "",
        f"Default `SimulationConfig` (tour_rooms={cfg.tour_rooms}, revisit_fraction={cfg.revisit_fraction}, "
        f"speed={cfg.speed} m/s, {cfg.beams} beams, scans {cfg.scan_rate_hz} Hz). Success = the tour visits "
        f"at least 3 rooms. **{ok}/{len(rows)} ipa maps succeed** (goal 15/20).",
        f"Machine: {meta['machine']}, load average at the end {tuple(round(x, 1) for x in meta['load_average'])} "
        "(shared with other jobs: times are rough).",
        "",
        "| map | ok | rooms | visits (distinct) | length m | duration s | scans | utterances (allocentric) "
        "| load s | simulate s | ray cast ms/scan |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows + gen:
        if "error" in r:
            lines.append(f"| {r['map']} | no | | | | | | | | | {r['error']} |")
            continue
        lines.append(
            f"| {r['map']} | {'yes' if r['ok'] else 'no'} | {r['rooms']} | {r['visits']} ({r['distinct_visits']}) "
            f"| {r['length_m']} | {r['duration_s']} | {r['scans']} | {r['utterances']} ({r['allocentric']}) "
            f"| {r['load_s']} | {r['simulate_s']} | {r['raycast_ms_per_scan']} |"
        )
    lines += ["", "Room categories given by the ipa rule (docs/simulator.md):", ""]
    for r in rows:
        if "categories" in r:
            lines.append(f"- {r['map']}: " + ", ".join(f"{k} {v}" for k, v in r["categories"].items()))
    write_results(OUT / "simulate_ipa.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    # No options: --help prints what the benchmark does and writes.
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
