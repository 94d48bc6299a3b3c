"""``merge.covisible_space`` chosen leave-one-building-out on the varied test bed, and scored on held-out tours.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.covisible_fit [--tours varied:lab_b_scan,...,real:freiburg-079]
        [--seeds 0,1,2] [--particles 10] [--thresholds 0.3,0.4,...] [--set SECTION.FIELD=VALUE] [--out PATH]

Each tour (``benchmarks.mapping.room_diagnostics``' ``real:LOG`` / ``varied:PLAN``; maps without language) is mapped
once with ``--set`` (``merge.covisible_space`` off); the option acts once, at the end of the tour (after the hall
merges, before ``regions.peek_regions``), so each threshold is then applied to a copy of the finished
maximum-likelihood particle's regions (``merge_covisible``, then ``split_peeks`` when ``--set`` turns the peeks on:
the order of :meth:`SemanticGraphMapper.finish`) and the map scored with the paper's metrics. Only the exported
particle is changed: a run with the option set merges every particle, which moves no weight, so the exported map
is the same.

The choice: per varied building, the threshold of highest mean Jaccard over the **other** varied buildings' tours
(ties to the larger threshold, the fewer merges); ``real:`` tours are scored at the threshold fitted on all varied
buildings. Writes ``benchmarks/results/covisible_fit.{json,md}`` (``--out`` to write elsewhere).
"""

from __future__ import annotations

import argparse
import copy
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.cli import config_overrides
from benchmarks.mapping.radish_common import RESULTS
from benchmarks.mapping.room_diagnostics import DIGEST, tour_events
from benchmarks.provenance import write_results
from mapping.config import ParticleConfig, SemmapConfig
from mapping.evaluation.map_metrics import evaluate_map
from mapping.filter.covisible_merge import merge_covisible
from mapping.filter.peeks import split_peeks
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper
from mapping.snapshot import build_snapshot
from mapping.trace import Trace


def score_tour(tour: str, seed: int, particles: int, overrides: dict[str, object],
               thresholds: list[float]) -> list[dict[str, object]]:
    """The tour's metrics with the option off and at each threshold (module docstring)."""
    events, truth = tour_events(tour, seed)
    peeks = bool(overrides.get("regions.peek_regions", False))
    base = {k: v for k, v in overrides.items() if k != "regions.peek_regions"}
    cfg = SemmapConfig(particles=ParticleConfig(count=particles, seed=seed)).with_overrides(base)
    mapper = SemanticGraphMapper(cfg).run(events)
    ml = mapper.ml_particle()
    kept = (copy.deepcopy(ml.topology), copy.deepcopy(ml.semantics), ml.merges)
    rows = []
    for k, tau in enumerate([None, *thresholds]):
        ml.topology, ml.semantics, ml.merges = copy.deepcopy(kept[0]), copy.deepcopy(kept[1]), kept[2]
        run = cfg.with_overrides({"merge.covisible_space": tau, "regions.peek_regions": peeks})
        merged = 0 if tau is None else merge_covisible(ml, config=run, evidence=mapper.evidence, trace=Trace())
        if peeks:
            split_peeks(ml, config=run, evidence=mapper.evidence, trace=Trace())
        m = evaluate_map(semantic_map(build_snapshot(mapper, version=-1 - k), input_digest=DIGEST), truth)
        rows.append({"tour": tour, "seed": seed, "threshold": tau, "jaccard": m.segmentation_accuracy,
                     "S_c": m.topology.compactness, "ceiling_S_c": m.ceiling.compactness,
                     "topological_error": m.topology.topological_error, "regions": m.map_regions, "merged": merged})
    ml.topology, ml.semantics, ml.merges = kept
    return rows


def building(tour: str) -> str:
    return tour.split(":", 1)[1]


def choose(rows: list[dict[str, object]], buildings: set[str], thresholds: list[float]) -> float:
    """The threshold of highest mean Jaccard over the varied tours of ``buildings`` (ties to the larger)."""
    mean = {t: np.mean([r["jaccard"] for r in rows if r["threshold"] == t and building(str(r["tour"])) in buildings])
            for t in thresholds}
    return max(thresholds, key=lambda t: (round(float(mean[t]), 6), t))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tours", default="varied:lab_b_scan,varied:lab_f_scan,varied:office_b,varied:office_f,"
                                       "varied:office_c,varied:office_g")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--thresholds", default="0.3,0.4,0.5,0.6,0.7,0.8,0.9,1.0")
    ap.add_argument("--set", action="append", default=[], help="SECTION.FIELD=VALUE (JSON value)")
    ap.add_argument("--out", type=Path, default=RESULTS / "covisible_fit")
    args = ap.parse_args()
    overrides = config_overrides(args.set)
    thresholds = [float(t) for t in args.thresholds.split(",")]
    rows: list[dict[str, object]] = []
    for tour in args.tours.split(","):
        for seed in (int(s) for s in args.seeds.split(",")):
            rows += score_tour(tour, seed, args.particles, overrides, thresholds)
            print(rows[-1 - len(thresholds)], flush=True)
    varied = {building(str(r["tour"])) for r in rows if str(r["tour"]).startswith("varied:")}
    chosen = {b: choose(rows, varied - {b}, thresholds) for b in sorted(varied)}
    everywhere = choose(rows, varied, thresholds) if varied else None
    scored = []
    by_tour: dict[tuple[str, int], dict[object, dict[str, object]]] = defaultdict(dict)
    for r in rows:
        by_tour[(str(r["tour"]), int(r["seed"]))][r["threshold"]] = r
    for (tour, seed), at in by_tour.items():
        tau = chosen.get(building(tour), everywhere) if tour.startswith("varied:") else everywhere
        off, on = at[None], at[tau] if tau is not None else at[None]
        scored.append({"tour": tour, "seed": seed, "threshold": tau, "off": off, "on": on})
    write_results(args.out.with_suffix(".json"), {"rows": rows, "chosen": chosen, "all_varied": everywhere,
                                                  "scored": scored})
    lines = [f"# merge.covisible_space, leave-one-building-out ({args.particles} particles)", "",
             f"Overrides: {args.set or 'none (defaults)'}. Threshold fitted on all varied buildings: {everywhere}.", "",
             "| tour | seed | threshold (fitted without the building) | off: Jaccard % / S_c÷ceil / topo err % / regions "
             "| on: Jaccard % / S_c÷ceil / topo err % / regions | Δ Jaccard (pts) |", "|---|---|---|---|---|---|"]

    def cell(r: dict[str, object]) -> str:
        return (f"{100 * float(r['jaccard']):.1f} / {float(r['S_c']) / max(float(r['ceiling_S_c']), 1e-9):.2f} / "
                f"{100 * float(r['topological_error']):.1f} / {r['regions']}")

    for s in scored:
        d = 100 * (float(s["on"]["jaccard"]) - float(s["off"]["jaccard"]))
        lines.append(f"| {s['tour']} | {s['seed']} | {s['threshold']} | {cell(s['off'])} | {cell(s['on'])} | {d:+.1f} |")
    for b in sorted({building(str(s["tour"])) for s in scored}):
        mine = [s for s in scored if building(str(s["tour"])) == b]
        off = 100 * np.mean([float(s["off"]["jaccard"]) for s in mine])
        on = 100 * np.mean([float(s["on"]["jaccard"]) for s in mine])
        lines.append(f"| **{b}** (mean) | | | {off:.1f} | {on:.1f} | {on - off:+.1f} |")
    write_results(args.out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
