"""The submap tests of closure verification (mapping/filter/closure_submaps.py) on *true* relations of a real log.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.submap_noise [--log aces] [--every 25] [--offsets 1,3,8]
        [--out benchmarks/results/closure_submap_noise]

Maps the log with one particle (the registered odometry chain is all the tests read), then, for every
``every``-th node n and each offset k, verifies the closure "node n+k at its chain pose in node n's frame": the
true relation, with the chain's own geometry, so every refusal is a false one. Reports per offset the median and
the worst of the submap score, the chain, the ambiguity ratio (second peak / peak), the free-space conflict
and the worst scan's conflict, beside the thresholds of the closures section.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from benchmarks.data import data_root
from benchmarks.provenance import write_results
from mapping.config import ClosureConfig, ParticleConfig, SemmapConfig
from mapping.filter.closure_submaps import SubmapVerifier
from mapping.geometry import compose
from mapping.pipeline import map_path

ROOT = Path(__file__).resolve().parents[2]
LOGS = {"aces": "rosbag/aces.sort.bag", "intel": "rosbag/intel.sort.bag", "fr079": "rosbag/fr079.sort.bag"}
FIELDS = ("score", "chain", "ambiguity", "conflict", "node_conflict")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--log", default="aces", choices=sorted(LOGS))
    ap.add_argument("--every", type=int, default=25)
    ap.add_argument("--offsets", default="1,3,8")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "closure_submap_noise"))
    args = ap.parse_args()
    cfg = SemmapConfig(particles=ParticleConfig(count=1, seed=0), closures=ClosureConfig(submap_fitness=0.5))
    mapper, _ = map_path(data_root() / "carmen_slam_benchmark" / LOGS[args.log], config=cfg)
    store = mapper.evidence.store
    verifier = SubmapVerifier(cfg, store)
    t = cfg.closures
    rows = []
    for k in (int(v) for v in args.offsets.split(",")):
        vals, refused = [], 0
        for n in range(20, len(store.nodes) - 20 - k, args.every):
            rel = np.zeros(3)
            for m in range(n + 1, n + k + 1):
                rel = compose(rel, store.odometry_edge(m)[0])
            v = verifier.verify(n, n + k, rel, 2.0)
            vals.append((v.score, v.chain, v.second / max(v.peak, 1e-9), v.conflict, v.node_conflict))
            refused += not v.accepted
        a = np.array(vals)
        worst = [a[:, 0].min(), a[:, 1].min(), a[:, 2].max(), a[:, 3].max(), a[:, 4].max()]
        rows.append({"offset": k, "pairs": len(vals), "refused": refused,
                     "median": dict(zip(FIELDS, np.median(a, axis=0).round(3).tolist())),
                     "worst": dict(zip(FIELDS, np.round(worst, 3).tolist()))})
    limits = {"score": t.submap_fitness, "chain": t.chain_nodes, "ambiguity": t.ambiguity_ratio,
              "conflict": t.conflict_max, "node_conflict": t.node_conflict_max}
    out = Path(args.out)
    write_results(out.with_suffix(".json"), {"log": args.log, "nodes": len(store.nodes), "limits": limits, "rows": rows})
    lines = [f"# Submap tests on true relations of {args.log} ({len(store.nodes)} nodes, every {args.every}th node)", "",
             "| offset k | pairs | refused | " + " | ".join(f"{f} median / worst (limit {limits[f]})" for f in FIELDS) + " |",
             "|---|---|---|" + "---|" * len(FIELDS)]
    for r in rows:
        cells = " | ".join(f"{r['median'][f]} / {r['worst'][f]}" for f in FIELDS)
        lines.append(f"| {r['offset']} | {r['pairs']} | {r['refused']} | {cells} |")
    write_results(out.with_suffix(".md"), "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
