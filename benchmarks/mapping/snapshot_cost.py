"""What the map snapshot costs (mapping/snapshot.py), and that taking one after every event leaves the map unchanged.

The speed tour of ``speed_tour_hash`` (10 particles) is mapped to ``--nodes`` nodes with ``mapper.snapshot()``
asked after every event, as a server applying one event per burst would. Reported: CPU ms of a snapshot after an
event that made a node and after semantic input (an appearance or an utterance: every particle read again), after
odometry or a scan between nodes (only the scan track renewed, or nothing), a cached snapshot, the first read of the scan track (registering every scan between nodes,
off the mapping path), and the mapper's own CPU per node for scale. Then the speed-tour hash of the run: equal to
``speed_tour_hash``'s when the snapshots changed nothing. CPU time (``time.process_time``) of this process only:
the region-match worker's is not counted, and a busy machine moves wall time more than CPU time.

    OMP_NUM_THREADS=1 SEMMAP_DATA=../shared/data python -m benchmarks.mapping.snapshot_cost --nodes 300
"""

from __future__ import annotations

import argparse
import hashlib
import time
from pathlib import Path

import numpy as np

from benchmarks.mapping.speed import make_tour
from benchmarks.mapping.speed_tour_hash import _update
from benchmarks.provenance import RESULTS, write_results
from mapping.filter import match_workers
from mapping.config import ParticleConfig, SemmapConfig
from mapping.events import OdometryEvent, ScanEvent
from mapping.semantic_graph import SemanticGraphMapper


def _ms(seconds: list[float]) -> dict[str, float]:
    a = np.asarray(seconds) * 1e3
    return {"count": len(a), "median_ms": round(float(np.median(a)), 3), "p90_ms": round(float(np.percentile(a, 90)), 3),
            "max_ms": round(float(a.max()), 3), "total_s": round(float(a.sum()) / 1e3, 3)}  # fmt: skip


def run(nodes: int) -> dict[str, object]:
    tour = make_tour(nodes)
    mapper = SemanticGraphMapper(SemmapConfig(particles=ParticleConfig(count=10, seed=0)))
    times: dict[str, list[float]] = {"node": [], "semantic": [], "between": []}
    mapping = 0.0
    for ev in tour.events:
        t0 = time.process_time()
        made = mapper.push(ev)
        t1 = time.process_time()
        mapper.snapshot()
        t2 = time.process_time()
        mapping += t1 - t0
        kind = "node" if made else "between" if isinstance(ev, (OdometryEvent, ScanEvent)) else "semantic"
        times[kind].append(t2 - t1)
        if len(mapper.nodes) >= nodes:
            break
    snap = mapper.snapshot()
    t0 = time.process_time()
    for _ in range(1000):
        mapper.snapshot()
    cached_us = (time.process_time() - t0) * 1e3
    t0 = time.process_time()
    track = snap.scans.poses()
    first_read = time.process_time() - t0
    h = hashlib.sha256()
    _update(h, mapper)
    before = h.hexdigest()[:8]
    mapper.finish()
    _update(h, mapper)
    match_workers.shutdown()
    return {
        "nodes": len(snap.nodes), "particles": len(snap.particles), "scans": len(track.t),
        "regions_ml": len(snap.ml.regions),
        "mapping_cpu_ms_per_node": round(mapping / len(snap.nodes) * 1e3, 2),
        "snapshot_after_a_node": _ms(times["node"]), "snapshot_after_semantic_input": _ms(times["semantic"]),
        "snapshot_between_nodes": _ms(times["between"]), "snapshot_at_last_node_ms": round(times["node"][-1] * 1e3, 3),
        "cached_snapshot_us": round(cached_us, 2),
        "scan_track_first_read_s": round(first_read, 2),
        "hash_before_finish": before, "hash_after_finish": h.hexdigest()[:8],
    }  # fmt: skip


def markdown(r: dict[str, object]) -> str:
    a, c, b = r["snapshot_after_a_node"], r["snapshot_after_semantic_input"], r["snapshot_between_nodes"]
    assert isinstance(a, dict) and isinstance(b, dict) and isinstance(c, dict)
    return "\n".join([
        "# Map snapshot cost (speed tour, 10 particles)", "",
        f"{r['nodes']} nodes, {r['scans']} scans; a snapshot asked after every event. CPU time of the mapper's process.",
        "", "| snapshot | events | median ms | p90 ms | max ms | total s |", "|---|---|---|---|---|---|",
        f"| after an event that made a node | {a['count']} | {a['median_ms']} | {a['p90_ms']} | {a['max_ms']} | {a['total_s']} |",
        f"| after an appearance or utterance (no node) | {c['count']} | {c['median_ms']} | {c['p90_ms']} | {c['max_ms']} | {c['total_s']} |",
        f"| after odometry or a scan between nodes | {b['count']} | {b['median_ms']} | {b['p90_ms']} | {b['max_ms']} | {b['total_s']} |",
        "",
        f"At the last node a snapshot costs {r['snapshot_at_last_node_ms']} ms; the mapper's own CPU is "
        f"{r['mapping_cpu_ms_per_node']} ms per node (this process). A cached snapshot: {r['cached_snapshot_us']} µs. "
        f"First read of the scan track (every scan between nodes registered to its node): {r['scan_track_first_read_s']} s.",
        "", f"Speed-tour hash with the snapshots taken: {r['hash_before_finish']} / {r['hash_after_finish']}.", "",
    ])  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--nodes", type=int, default=300)
    ap.add_argument("--out", type=Path, default=RESULTS / "snapshot_cost")
    args = ap.parse_args()
    r = run(args.nodes)
    write_results(args.out.with_suffix(".json"), r)
    write_results(args.out.with_suffix(".md"), markdown(r))
    print(markdown(r))


if __name__ == "__main__":
    main()
