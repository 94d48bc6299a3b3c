"""Candidate regions (issue 19 item 3) before/after on the grounding benchmark's tours: Fig. 8 and the language gain.

Maps each simulated tour with language twice, seed by seed: the default grounding ("before") and with
``candidate_regions`` on ("after") (``benchmarks.language.grounding``'s ``tours``; 10 particles), and without language
once, or reuses the without column of an earlier results file (``--without-from``: the paired change of the gain is
then exact, since both runs subtract the same values, but the absolute gains are against that file's maps). Reports
per seed the language gain (mean over the tour's categories of with − without, points) and the Fig. 8 count (named
label first among the mapped referents of never-labelled-landmark utterances), before and after, their totals, and
the paired change with 95 % bootstrap intervals (``grounding.compare``). The file is rewritten after every seed.

Run: ``OMP_NUM_THREADS=1 python -m benchmarks.language.candidate_regions --seeds 8 [--first 100] [--tours DIR]
[--without-from FILE]`` → ``--out`` (default ``benchmarks/results/language_candidate_regions.json`` and ``.md``).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.language import grounding
from benchmarks.provenance import RESULTS, write_results

OUT = RESULTS / "language_candidate_regions.json"
OPTION = {"candidate_regions": True}


def run(seed: int, tour_dir: Path | None, without: dict | None) -> tuple[dict, dict]:
    """(before, after) results of ``grounding.tours`` on one seed, the after run reusing the before's without column
    (or both ``without``)."""
    before = grounding.tours([seed], tour_dir=tour_dir, without=without)
    before["fig8_cases"] = list(before["fig8_cases"])
    grounding.CASES.clear()  # the benchmark's module-level record of Fig. 8 cases
    after = grounding.tours([seed], language=OPTION, tour_dir=tour_dir, without=before["semantic_accuracy"]["without"])
    after["fig8_cases"] = list(after["fig8_cases"])
    grounding.CASES.clear()
    before["language_overrides"], after["language_overrides"] = {}, OPTION
    return before, after


def per_seed(res: dict) -> dict[str, dict[str, float]]:
    """Seed → the tour's gain (points, mean over its categories of with − without) and its Fig. 8 hits / mapped."""
    acc = res["semantic_accuracy"]
    out: dict[str, dict[str, float]] = {}
    hits: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for c in res["fig8_cases"]:
        if c["mapped"]:
            t = str(c["tour"]).removeprefix("tour")
            hits[t][0] += int(c["named_first"])
            hits[t][1] += 1
    for seed in map(str, res["seeds"]):
        gains = [acc["with"][c]["per_tour"][seed] - acc["without"][c]["per_tour"][seed] for c in acc["with"]
                 if c != "_all" and seed in acc["with"][c]["per_tour"] and seed in acc["without"][c].get("per_tour", {})]
        out[seed] = {"gain_points": 100.0 * float(np.mean(gains)), "fig8_named_first": hits[seed][0],
                     "fig8_mapped": hits[seed][1]}
    return out


def summary(before: dict, after: dict) -> dict:
    """Before/after of one seed set: per seed, totals, the paired change with intervals and the default rule."""
    b, a = per_seed(before), per_seed(after)
    fig8 = {k: (sum(int(v["fig8_named_first"]) for v in d.values()), sum(int(v["fig8_mapped"]) for v in d.values()))
            for k, d in (("before", b), ("after", a))}
    change = grounding.compare(before, after)
    gain_ci = change["mean_gain_change_ci95"]
    return {
        "seeds": before["seeds"],
        "per_seed": {s: {"before": b[s], "after": a[s]} for s in b},
        "mean_gain_points": {k: 100.0 * grounding._gain(r["semantic_accuracy"], [str(t) for t in r["seeds"]])
                             for k, r in (("before", before), ("after", after))},
        "fig8_named_first_of_mapped": {k: {"named_first": v[0], "mapped": v[1], "fraction": v[0] / max(v[1], 1)}
                                       for k, v in fig8.items()},
        "worst_seed_gain_points": {k: min(v["gain_points"] for v in d.values()) for k, d in (("before", b), ("after", a))},
        "paired_change": change,
        # default only if better on Fig. 8 and the gain not worse beyond noise (its interval reaching 0 or above)
        "better_on_fig8": change["fig8_named_first_change"] > 0,
        "gain_not_worse_beyond_noise": gain_ci[1] >= 0.0,
    }


def markdown(sets: list[dict]) -> str:
    lines = ["# Candidate regions: before/after on the grounding benchmark", "",
             "| seeds | mean gain before → after (points) | worst seed gain | Fig. 8 named first of mapped | "
             "Δ gain (95 %) | Δ Fig. 8 (95 %) |", "|---|---|---|---|---|---|"]
    for s in sets:
        g, w, f, c = s["mean_gain_points"], s["worst_seed_gain_points"], s["fig8_named_first_of_mapped"], s["paired_change"]
        lines.append(f"| {s['seeds'][0]}–{s['seeds'][-1]} | {g['before']:+.1f} → {g['after']:+.1f} | "
                     f"{w['before']:+.1f} → {w['after']:+.1f} | {f['before']['named_first']}/{f['before']['mapped']} → "
                     f"{f['after']['named_first']}/{f['after']['mapped']} | {100 * c['mean_gain_change']:+.1f} "
                     f"({100 * c['mean_gain_change_ci95'][0]:+.1f} … {100 * c['mean_gain_change_ci95'][1]:+.1f}) | "
                     f"{c['fig8_named_first_change']:+d} ({c['fig8_named_first_change_ci95'][0]:+.0f} … "
                     f"{c['fig8_named_first_change_ci95'][1]:+.0f}) |")
    lines += ["", "Per seed (gain in points; Fig. 8 named first / mapped), before → after:", "",
              "| seed | gain | Fig. 8 |", "|---|---|---|"]
    for s in sets:
        for seed, v in s["per_seed"].items():
            b, a = v["before"], v["after"]
            lines.append(f"| {seed} | {b['gain_points']:+.1f} → {a['gain_points']:+.1f} | {b['fig8_named_first']}/"
                         f"{b['fig8_mapped']} → {a['fig8_named_first']}/{a['fig8_mapped']} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--tours", type=Path, default=None, help="keep the simulated tours here (reused when present)")
    ap.add_argument("--without-from", type=Path, default=None,
                    help="reuse the without-language column of this results file of benchmarks.language.grounding "
                         "(it must hold the seeds): exact paired change, absolute gains against its maps")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    without = None
    if args.without_from is not None:
        without = json.loads(args.without_from.read_text())["semantic_accuracy"]["without"]
        absent = [s for s in range(args.first, args.first + args.seeds) if str(s) not in without["_all"]["per_tour"]]
        if absent:
            raise SystemExit(f"--without-from {args.without_from}: no without-language values for seeds {absent}")
    befores: list[dict] = []
    afters: list[dict] = []
    for seed in range(args.first, args.first + args.seeds):
        b, a = run(seed, args.tours, without)
        befores.append(b)
        afters.append(a)
        sets = [summary(grounding.pool(befores), grounding.pool(afters))]
        payload = {"option": OPTION, "without_from": str(args.without_from) if args.without_from else None,
                   "seeds_done": len(befores), "seed_sets": sets}
        write_results(args.out, payload, sys.argv)
        write_results(args.out.with_suffix(".md"), markdown(sets), sys.argv)
        print(markdown(sets), flush=True)


if __name__ == "__main__":
    main()
