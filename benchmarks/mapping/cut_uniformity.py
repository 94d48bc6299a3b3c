"""Does the path's width change where eq. 6 cuts? The uniformity of every cut proposed along the ML lineage.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.cut_uniformity [--tours varied:office_g,varied:lab_b_scan]
        [--seeds 0] [--reach 2] [--out PATH]

Each tour (``benchmarks.mapping.room_diagnostics``' ``real:``/``sim:``/``varied:`` tours) is mapped with the
defaults (10 particles); every bisection proposal of the maximum-likelihood particle's lineage is read against
the true rooms (``at_door``: the two sides' majority rooms differ, ``in_room``: the same room) with its Nc, eq. 6's
P and :meth:`mapping.filter.doorways.Passages.uniformity` (the largest ``|ln(p / w)|`` between a crossing's
passage and the ``--reach`` stretches either side of it: 0 when the space goes on as wide through the cut).
Writes ``benchmarks/results/cut_uniformity.{json,md}`` (``--out`` to write elsewhere).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from benchmarks.mapping.radish_common import RESULTS
from benchmarks.mapping.room_diagnostics import majority, tour_events
from benchmarks.mapping.segmentation_diagnostics import LineageLog
from benchmarks.provenance import write_results
from mapping.config import ParticleConfig, SemmapConfig
from mapping.semantic_graph import SemanticGraphMapper

RATIOS = (1.1, 1.15, 1.3)


def proposals(tour: str, seed: int, reach: int) -> list[dict[str, object]]:
    events, truth = tour_events(tour, seed)
    cfg = SemmapConfig(particles=ParticleConfig(count=10, seed=seed))
    log = LineageLog()
    mapper = SemanticGraphMapper(cfg, observers=[log])
    log.mapper = mapper
    mapper.run(events)
    true = [truth.at(n.t).region for n in mapper.nodes]
    passages = mapper.evidence.similarity.passages
    out = []
    for rec in log.of(mapper.ml_particle()):
        if rec["kind"] != "bisect":
            continue
        moved = set(rec["moved"])
        kept = set(rec["members"]) - moved
        if not moved or not kept:
            continue
        (rm, _), (rk, _) = majority(moved, true), majority(kept, true)
        u = passages.uniformity(rec["members"], moved, door_width=cfg.doorways.width, reach=reach)
        out.append({"tour": tour, "seed": seed, "n": rec["n"], "outcome": rec["outcome"],
                    "where": "at_door" if rm != rk else "in_room", "ncut": round(rec["ncut"], 3),
                    "prob": round(rec["prob"], 3), "sizes": [len(moved), len(kept)],
                    "uniformity": None if u is None else (u if math.isinf(u) else round(u, 3))})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tours", default="varied:office_g,varied:lab_b_scan,varied:lab_f_scan")
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--reach", type=int, default=2)
    ap.add_argument("--out", type=Path, default=RESULTS / "cut_uniformity")
    args = ap.parse_args()
    rows: list[dict[str, object]] = []
    for tour in args.tours.split(","):
        for seed in (int(s) for s in args.seeds.split(",")):
            rows += proposals(tour, seed, args.reach)
            print(tour, seed, len(rows), flush=True)
    write_results(args.out.with_suffix(".json"), rows, indent=1)
    lines = [f"# Uniformity of the cuts eq. 6 proposed (ML lineage, 10 particles, reach {args.reach})", "",
             "| tour | seed | outcome | where | proposals | uniform at ratio " + " / ".join(map(str, RATIOS))
             + " | Nc of the uniform (ratio 1.1) | uniformity of the accepted (sorted) |",
             "|---|---|---|---|---|---|---|---|"]
    keys = sorted({(r["tour"], r["seed"], r["outcome"], r["where"]) for r in rows})
    for key in keys:
        sel = [r for r in rows if (r["tour"], r["seed"], r["outcome"], r["where"]) == key]
        us = [r["uniformity"] for r in sel if r["uniformity"] is not None]
        counts = " / ".join(str(sum(u <= math.log(q) for u in us)) for q in RATIOS)
        nc = sorted(r["ncut"] for r in sel if r["uniformity"] is not None and r["uniformity"] <= math.log(RATIOS[0]))
        nc_s = f"{nc[0]:.2f}-{nc[-1]:.2f}" if nc else "–"
        acc = " ".join("inf" if math.isinf(u) else f"{u:.2f}" for u in sorted(us)) if key[2] == "accepted" else ""
        lines.append(f"| {key[0]} | {key[1]} | {key[2]} | {key[3]} | {len(sel)} | {counts} | {nc_s} | {acc} |")
    write_results(args.out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
