"""The tour set of ``benchmarks.mapping.quality`` mapped with the defaults and with a config change, paired per tour.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.paired_quality [--profile NAME] [--set SECTION.FIELD=VALUE ...]
        [--floors F1,F2] [--seeds 0-2] [--particles 10] [--cache ROWS.jsonl] [--out PATH]

The same tours (5 generated + 8 ipa floors x seeds 0-2, simulated as ``quality`` does) and the same method
configuration (``quality.make_config`` with ``regions.baseline = none``); the old-framework baseline is not run.
Each tour is mapped by both arms in one process, one after the other, and scored on the ML particle: S_c / ceiling,
topological error, segmentation Jaccard, wall and CPU ms/node. Jobs run seed by seed (every floor at seed 0, then
seed 1, ...), each finished tour appended to ``--cache`` (reused when the command is run again, and its defaults
arm by any other candidate on that tour), so a run stopped early holds whole seeds. Reported: every tour's pair
and difference (candidate - defaults), the means per seed and per floor, the worst floor, and the mean paired
difference with its standard error and a bootstrap 95 % interval over tours. Default candidate: the three
consecutive-registration options of issue 18; with ``--profile NAME`` (docs/config.md, "Profiles") the candidate is
that profile, then the ``--set`` options. Writes benchmarks/results/paired_quality.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from benchmarks.cli import config_overrides, int_ranges, profile_option
from benchmarks.mapping.paired_speed import CONSEC
from benchmarks.mapping.quality import IPA_FLOORS, make_config, make_tour
from benchmarks.provenance import write_results

ROOT = Path(__file__).resolve().parents[2]
ARMS = ("defaults", "candidate")
METRICS = ("sc_ratio", "topological_error", "jaccard")
LOWER_IS_BETTER = ("topological_error", "ms_per_node", "cpu_ms_per_node")


def score_one(
    floor: str, seed: int, particles: int, overrides: dict[str, object], defaults: dict[str, object] | None = None
) -> dict[str, object]:
    """One tour mapped by both arms: ``{"floor", "seed", "length_m", "defaults": {...}, "candidate": {...}}``;
    ``defaults``: that arm's scores from an earlier run of the same tour (not mapped again)."""
    from mapping.evaluation.map_metrics import evaluate_map
    from mapping.io.truth import Truth
    from mapping.map_export import semantic_map
    from mapping.odometry_delay import with_estimated_delay
    from mapping.semantic_graph import SemanticGraphMapper

    tour = make_tour(floor, seed)
    truth = Truth(tour.truth)
    row: dict[str, object] = {"floor": floor, "seed": seed, "length_m": round(tour.length, 1)}
    if defaults is not None:
        row["defaults"] = defaults
    for arm in ARMS[1:] if defaults is not None else ARMS:
        cfg = make_config("none", particles, seed, overrides if arm == "candidate" else None)
        cpu0, t0 = time.process_time(), time.perf_counter()
        cfg = with_estimated_delay(cfg, tour.events)  # nodes.odometry_delay_auto: the whole tour first, as map_path
        mapper = SemanticGraphMapper(cfg).run(tour.events)
        wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
        m = evaluate_map(semantic_map(mapper, input_digest="sha256:" + "0" * 64), truth)
        n = max(m.nodes, 1)
        row[arm] = {
            "nodes": m.nodes,
            "regions": m.map_regions,
            "S_c": round(m.topology.compactness, 4),
            "ceiling_S_c": round(m.ceiling.compactness, 4),
            "sc_ratio": round(m.topology.compactness / m.ceiling.compactness, 4) if m.ceiling.compactness else None,
            "topological_error": round(m.topology.topological_error, 4),
            "jaccard": round(m.segmentation_accuracy, 4),
            "ms_per_node": round(1000 * wall / n, 1),
            "cpu_ms_per_node": round(1000 * cpu / n, 1),
        }
    return row


def paired(rows: list[dict], metric: str, *, draws: int = 2000, seed: int = 0) -> dict[str, object]:  # type: ignore[type-arg]
    """Candidate - defaults of ``metric`` over ``rows``: every tour's difference, mean, standard error, min, max,
    a bootstrap 95 % interval of the mean (resampling tours), and how many tours got better / worse / stayed."""
    d = np.array([r["candidate"][metric] - r["defaults"][metric] for r in rows], dtype=float)
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, len(d), size=(draws, len(d)))].mean(axis=1) if len(d) else np.array([np.nan])
    sign = -1.0 if metric in LOWER_IS_BETTER else 1.0
    return {
        "diffs": [round(float(x), 4) for x in d],
        "mean": float(d.mean()) if len(d) else None,
        "se": float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else None,
        "min": float(d.min()) if len(d) else None,
        "max": float(d.max()) if len(d) else None,
        "ci95": [float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))],
        "better": int(np.sum(sign * d > 1e-9)),
        "worse": int(np.sum(sign * d < -1e-9)),
        "same": int(np.sum(np.abs(d) <= 1e-9)),
    }


def group_means(rows: list[dict], key: str) -> dict[str, dict[str, dict[str, float]]]:  # type: ignore[type-arg]
    """``{group: {arm: {metric: mean}}}`` with rows grouped by ``key`` ("seed" or "floor")."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for g in dict.fromkeys(str(r[key]) for r in rows):
        mine = [r for r in rows if str(r[key]) == g]
        out[g] = {arm: {m: float(np.mean([r[arm][m] for r in mine])) for m in METRICS} for arm in ARMS}
    return out


def report(rows: list[dict], overrides: dict[str, object], particles: int) -> str:  # type: ignore[type-arg]
    lines = [f"# Tour set paired per tour: defaults vs {', '.join(f'{k} = {v}' for k, v in overrides.items())}, "
             f"ML particle, {particles} particles", "",
             "| floor | seed | nodes d / c | S_c/ceiling d | c | Δ | topo err d | c | Δ | Jaccard d | c | Δ "
             "| ms/node d | c | CPU ms/node d | c |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        d, c = r["defaults"], r["candidate"]
        lines.append(
            f"| {r['floor']} | {r['seed']} | {d['nodes']} / {c['nodes']} | {d['sc_ratio']:.3f} | {c['sc_ratio']:.3f} | "
            f"{c['sc_ratio'] - d['sc_ratio']:+.3f} | {100 * d['topological_error']:.1f}% | "
            f"{100 * c['topological_error']:.1f}% | {100 * (c['topological_error'] - d['topological_error']):+.1f} | "
            f"{d['jaccard']:.3f} | {c['jaccard']:.3f} | {c['jaccard'] - d['jaccard']:+.3f} | {d['ms_per_node']} | "
            f"{c['ms_per_node']} | {d['cpu_ms_per_node']} | {c['cpu_ms_per_node']} |"
        )
    lines += ["", f"## Paired difference, candidate - defaults, {len(rows)} tours", "",
              "| metric | mean defaults | mean candidate | Δ mean ± SE | 95 % bootstrap | min | max | better / worse / same |",
              "|---|---|---|---|---|---|---|---|"]
    for m in METRICS + ("cpu_ms_per_node",):
        p = paired(rows, m)
        md, mc = (float(np.mean([r[a][m] for r in rows])) for a in ARMS)
        lines.append(f"| {m} | {md:.4f} | {mc:.4f} | {p['mean']:+.4f} ± {p['se'] or 0:.4f} | "
                     f"[{p['ci95'][0]:+.4f}, {p['ci95'][1]:+.4f}] | {p['min']:+.4f} | {p['max']:+.4f} | "  # type: ignore[index]
                     f"{p['better']} / {p['worse']} / {p['same']} |")
    cpu = [r["candidate"]["cpu_ms_per_node"] / r["defaults"]["cpu_ms_per_node"] for r in rows]
    lines += ["", f"CPU ms/node ratio candidate / defaults per tour: median {np.median(cpu):.2f} "
              f"(min {min(cpu):.2f}, max {max(cpu):.2f})."]
    for key in ("seed", "floor"):
        g = group_means(rows, key)
        lines += ["", f"## Means per {key}", "",
                  f"| {key} | S_c/ceiling d / c | topo err d / c | Jaccard d / c |", "|---|---|---|---|"]
        for name, v in g.items():
            d, c = v["defaults"], v["candidate"]
            lines.append(f"| {name} | {d['sc_ratio']:.3f} / {c['sc_ratio']:.3f} | "
                         f"{100 * d['topological_error']:.1f}% / {100 * c['topological_error']:.1f}% | "
                         f"{d['jaccard']:.3f} / {c['jaccard']:.3f} |")
        if key == "floor":
            for arm in ARMS:
                worst = min(g, key=lambda f: g[f][arm]["jaccard"])
                lines.append(f"\nWorst floor by mean Jaccard, {arm}: {worst} ({g[worst][arm]['jaccard']:.3f}); by "
                             f"mean S_c/ceiling: {min(g, key=lambda f: g[f][arm]['sc_ratio'])}.")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="the candidate's options (default: " + " ".join(CONSEC) + ", none with --profile)")
    ap.add_argument("--floors", default="", metavar="F1,F2", help="a subset of the tour set (default: all 13)")
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--cache", type=Path, default=None, help="JSON lines of finished tours, reused and appended")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "paired_quality"))
    profile_option(ap, help="the candidate's config profile, its --set options applied after (default: paper, the "
                   "defaults; docs/config.md, \"Profiles\")")
    args = ap.parse_args()
    overrides = config_overrides(args.set or ([] if args.profile != "paper" else CONSEC), profile=args.profile)
    every = [f"gen:{i}" for i in range(1, 6)] + IPA_FLOORS
    floors = args.floors.split(",") if args.floors else every
    unknown = [f for f in floors if f not in every]
    if unknown:
        raise SystemExit(f"--floors: {', '.join(unknown)} not in the tour set ({', '.join(every)})")
    done: dict[tuple[str, int], dict] = {}  # type: ignore[type-arg]
    base: dict[tuple[str, int], dict] = {}  # type: ignore[type-arg]  # the defaults arm of any cached candidate
    if args.cache and args.cache.exists():
        for line in args.cache.read_text().splitlines():
            r = json.loads(line)
            if r.get("particles") == args.particles:
                base[(r["floor"], r["seed"])] = r["defaults"]
                if r.get("overrides") == overrides:
                    done[(r["floor"], r["seed"])] = r
    rows = []
    for seed in int_ranges(args.seeds):
        for floor in floors:
            row = done.get((floor, seed))
            if row is None:
                scored = score_one(floor, seed, args.particles, overrides, base.get((floor, seed)))
                row = {**scored, "overrides": overrides, "particles": args.particles}
                if args.cache:
                    with args.cache.open("a") as f:
                        f.write(json.dumps(row) + "\n")
            rows.append(row)
            d, c = row["defaults"], row["candidate"]
            print(f"{floor} s{seed}: Jaccard {d['jaccard']:.3f} -> {c['jaccard']:.3f}, S_c/ceiling "
                  f"{d['sc_ratio']:.3f} -> {c['sc_ratio']:.3f}, CPU ms/node {d['cpu_ms_per_node']} -> "
                  f"{c['cpu_ms_per_node']}", flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    summary = {m: paired(rows, m) for m in METRICS + ("cpu_ms_per_node", "ms_per_node")}
    write_results(out.with_suffix(".json"), {"profile": args.profile, "overrides": overrides, "particles": args.particles,
                                             "paired": summary, "rows": rows}, indent=1)
    text = report(rows, overrides, args.particles)
    write_results(out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
