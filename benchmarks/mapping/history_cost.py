"""What the snapshot's history (the ML particle after every node, ``MapSnapshot.history``) costs on a long tour.

The speed tour (``benchmarks.mapping.speed.make_tour``, 10 particles) is mapped to ``--nodes`` nodes. Reported: the
bytes of array data the history holds (``history.nbytes()``) against what full copies of every step would hold, the
number of pose keyframes, the CPU time of recording one step (a second recorder fed the same ML particle after
every node: the operation the mapper runs), the time to rebuild a step (``history.at(n)``) at a few n, and the
mapper's own CPU per node for scale.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.history_cost --nodes 1000
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from benchmarks.mapping.speed import make_tour
from benchmarks.provenance import RESULTS, write_results
from mapping.config import ParticleConfig, SemmapConfig
from mapping.semantic_graph import SemanticGraphMapper
from mapping.snapshot import HistoryRecorder


def run(nodes: int) -> dict[str, object]:
    tour = make_tour(nodes)
    mapper = SemanticGraphMapper(SemmapConfig(particles=ParticleConfig(count=10, seed=0)))
    shadow = HistoryRecorder()
    record: list[float] = []
    mapping = 0.0
    full_bytes = 0  # what a full copy of region_of (int32), poses and every region's distributions per step holds
    for ev in tour.events:
        t0 = time.process_time()
        made = mapper.push(ev)
        mapping += time.process_time() - t0
        if not made:
            continue
        ml = mapper.ml_particle()
        weight = float(mapper.weights()[mapper.particles.index(ml)])
        t0 = time.process_time()
        shadow.record(ml, weight)
        record.append(time.process_time() - t0)
        n = len(mapper.nodes)
        regions = mapper.snapshot().history.region_counts()[-1]
        sizes = len(ml.semantics.categories) + len(ml.semantics.labels)
        full_bytes += 4 * n + 24 * n + 4 * sizes * regions
        if n >= nodes:
            break
    history = mapper.snapshot().history
    n = history.count
    rebuild = {}
    for k in sorted({1, n // 4, n // 2, 3 * n // 4, n}):
        t0 = time.perf_counter()
        history.at(k)
        rebuild[str(k)] = round(1e3 * (time.perf_counter() - t0), 2)
    keyframes = history.keyframes()
    a = np.asarray(record) * 1e3
    return {
        "nodes": n, "history_bytes": history.nbytes(), "full_copies_bytes": full_bytes, "keyframes": keyframes,
        "record_ms_median": round(float(np.median(a)), 3), "record_ms_p90": round(float(np.percentile(a, 90)), 3),
        "record_ms_at_last_node": round(float(a[-1]), 3), "rebuild_ms": rebuild,
        "mapper_cpu_ms_per_node": round(1e3 * mapping / n, 1),
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--nodes", type=int, default=1000)
    args = ap.parse_args()
    r = run(args.nodes)
    write_results(RESULTS / "history_cost.json", r, indent=2)
    md = [
        f"# The snapshot's history on the speed tour: {r['nodes']} nodes, 10 particles", "",
        "| held (MB) | full copies (MB) | pose keyframes | record a step, median / p90 / last (ms) | mapper CPU per node (ms) |",
        "|---|---|---|---|---|",
        f"| {r['history_bytes'] / 2**20:.2f} | {r['full_copies_bytes'] / 2**20:.2f} | {r['keyframes']} | "
        f"{r['record_ms_median']} / {r['record_ms_p90']} / {r['record_ms_at_last_node']} | {r['mapper_cpu_ms_per_node']} |",
        "", "Rebuilding a step (`history.at(n)`, ms): " + ", ".join(f"n={k}: {v}" for k, v in r["rebuild_ms"].items()) + ".",
    ]  # fmt: skip
    write_results(RESULTS / "history_cost.md", "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
