"""Mapping quality against ground truth (ICRA 2014 Table I/II metrics) on simulated tours.

For every floor (generated office floors and real ipa floor plans) and seed: simulate a
guided tour, map it with the semantic-graph filter and with the old-framework baseline
(fixed-size sequential regions, no bisection, no merges), and score the maximum-likelihood
map: compactness S_c (eq. 13) beside the S_c of the ground-truth segmentation (the ceiling),
topological error and segmentation Jaccard.

    python -m benchmarks.mapping.quality            # 5 generated + 8 ipa floors x 3 seeds
    python -m benchmarks.mapping.quality --quick    # 2 generated floors x 1 seed
    python -m benchmarks.mapping.quality --floors Freiburg79_scan --out PATH   # a subset of the floors x 3 seeds
    python -m benchmarks.mapping.quality --set edges.finish_proposals=merge \
        --out benchmarks/results/mapping_quality_finish_merge     # an opt-in config field

Writes benchmarks/results/mapping_quality.{json,md}.
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from benchmarks.cli import overrides_needing_out
from benchmarks.provenance import write_results
from mapping.config import ParticleConfig, SemmapConfig, SimulationConfig
from mapping.evaluation.map_metrics import evaluate_map
from mapping.io.truth import Truth
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper
from mapping.simulation.generated_floor import generated_floor
from mapping.simulation.ipa_floor import ipa_floor
from mapping.simulation.simulator import simulate_tour

ROOT = Path(__file__).resolve().parents[2]

IPA_FLOORS = ["lab_ipa", "lab_c_scan", "Freiburg52_scan", "Freiburg79_scan", "lab_d_scan", "office_a", "office_d", "office_e"]


def make_tour(floor_name: str, seed: int):  # type: ignore[no-untyped-def]
    """The simulated tour of one (floor, seed) job: a generated floor ``gen:N`` or an ipa floor plan."""
    floor = generated_floor(seed=int(floor_name.split(":")[1])) if floor_name.startswith("gen:") else ipa_floor(floor_name)
    return simulate_tour(floor, config=SimulationConfig(), rng=np.random.default_rng(seed))


def make_config(mode: str, particles: int, seed: int, overrides: dict[str, object] | None = None) -> SemmapConfig:
    """The mapper configuration of one run (``mode``: regions.baseline); ``overrides`` ({"SECTION.FIELD": value},
    :func:`benchmarks.cli.config_overrides`)."""
    cfg = SemmapConfig(particles=ParticleConfig(count=particles, seed=seed))
    return cfg.with_overrides({"regions.baseline": mode, **(overrides or {})})


def run_one(job: tuple) -> dict[str, object]:  # type: ignore[type-arg]
    floor_name, seed, particles, *rest = job
    overrides = rest[0] if rest else {}
    tour = make_tour(floor_name, seed)
    truth = Truth(tour.truth)
    row: dict[str, object] = {"floor": floor_name, "seed": seed, "length_m": round(tour.length, 1)}
    for mode in ("none", "fixed"):
        cfg = make_config(mode, particles, seed, overrides if mode == "none" else None)
        t0 = time.perf_counter()
        mapper = SemanticGraphMapper(cfg).run(tour.events)
        dt = time.perf_counter() - t0
        m = evaluate_map(semantic_map(mapper, input_digest="sha256:" + "0" * 64), truth)
        key = "method" if mode == "none" else "baseline"
        row[key] = {
            "nodes": m.nodes,
            "regions": m.map_regions,
            "S_c": round(m.topology.compactness, 4),
            "topological_error": round(m.topology.topological_error, 4),
            "jaccard": round(m.segmentation_accuracy, 4),
            "ms_per_node": round(1000 * dt / max(m.nodes, 1), 1),
        }
        row["ceiling_S_c"] = round(m.ceiling.compactness, 4)
        row["true_regions"] = m.true_regions
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "mapping_quality"))
    ap.add_argument("--floors", default="", metavar="F1,F2",
                    help="a subset of the tour set's floors (gen:N or ipa names), 3 seeds; use with --out")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="override a config field of the method's runs (not the baseline); use with --out")
    args = ap.parse_args()
    overrides = overrides_needing_out(args.set, out_given=Path(args.out) != ROOT / "benchmarks" / "results" / "mapping_quality")
    every = [f"gen:{i}" for i in range(1, 6)] + IPA_FLOORS
    if args.floors:
        floors, seeds = args.floors.split(","), [0, 1, 2]
        unknown = [f for f in floors if f not in every]
        if unknown:
            raise SystemExit(f"--floors: {', '.join(unknown)} not in the tour set ({', '.join(every)})")
        if Path(args.out) == ROOT / "benchmarks" / "results" / "mapping_quality":
            raise SystemExit("--floors: give --out too (the default results are those of the whole tour set)")
    elif args.quick:
        floors, seeds = ["gen:1", "gen:2"], [0]
    else:
        floors, seeds = every, [0, 1, 2]
    jobs = [(f, s, args.particles, overrides) for f in floors for s in seeds]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        rows = list(pool.map(run_one, jobs))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_results(out.with_suffix(".json"), rows, indent=1)
    lines = [
        "# Mapping quality (ICRA 2014 §V metrics), ML particle, "
        f"{args.particles} particles" + "".join(f", {k} = {v}" for k, v in overrides.items()),
        "",
        "| floor | seed | m | nodes | ceiling S_c | S_c | S_c baseline | S_c/ceiling | topo err | topo err base | Jaccard | Jaccard base | ms/node |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        a, b = r["method"], r["baseline"]
        ratio = a["S_c"] / r["ceiling_S_c"] if r["ceiling_S_c"] else float("nan")
        lines.append(
            f"| {r['floor']} | {r['seed']} | {r['length_m']} | {a['nodes']} | {r['ceiling_S_c']:.3f} | {a['S_c']:.3f} | "
            f"{b['S_c']:.3f} | {ratio:.2f} | {100 * a['topological_error']:.1f}% | {100 * b['topological_error']:.1f}% | "
            f"{a['jaccard']:.3f} | {b['jaccard']:.3f} | {a['ms_per_node']} |"
        )

    def med(key: str, part: str) -> float:
        return float(np.median([r[part][key] for r in rows]))  # type: ignore[index]

    ratios = [r["method"]["S_c"] / r["ceiling_S_c"] for r in rows if r["ceiling_S_c"]]  # type: ignore[index]
    lines += [
        "",
        f"Medians: S_c {med('S_c', 'method'):.3f} (baseline {med('S_c', 'baseline'):.3f}), "
        f"S_c/ceiling {np.median(ratios):.2f}, topological error {100 * med('topological_error', 'method'):.1f}% "
        f"(baseline {100 * med('topological_error', 'baseline'):.1f}%), Jaccard {med('jaccard', 'method'):.3f} "
        f"(baseline {med('jaccard', 'baseline'):.3f}).",
        "Targets (issue 3): S_c >= 0.85 x ceiling, topological error <= 3 %, mean Jaccard >= 0.6.",
    ]
    write_results(out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
