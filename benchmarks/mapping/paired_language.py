"""The language gain of ``benchmarks.language.grounding`` with the defaults and with a config change, paired per tour.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.paired_language [--set SECTION.FIELD=VALUE ...] [--seeds 10]
        [--first 0] [--tours DIR] [--cache ROWS.jsonl] [--particle-seed 0] [--out PATH]

The grounding benchmark's narrated tours (``semmap simulate --seed S``), each mapped four times (defaults and
candidate, each without and with ``language.enabled``; 10 particles, the default config otherwise, as
``grounding`` maps them) and scored like ``grounding``: semantic accuracy per category of the ML particle's map
as mapped (``--particle-seed``: both arms' ``particles.seed``, a second draw of the filters). The language gain
is grounding's headline, the mean over categories of (with - without) of the per-category means over tours; per
tour, the mean over that tour's categories. Tours run in order and are appended to ``--cache`` (reused). Default
candidate: the three consecutive-registration options of issue 18. Writes benchmarks/results/paired_language.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.cli import config_overrides
from benchmarks.mapping.paired_quality import ARMS, paired
from benchmarks.mapping.paired_speed import CONSEC
from benchmarks.provenance import write_results

ROOT = Path(__file__).resolve().parents[2]


def score_tour(tour: Path, overrides: dict[str, object], *,
               particle_seed: int = 0) -> dict[str, dict[str, dict[str, float]]]:
    """``{arm: {"without"|"with": {category: accuracy, "_all": ...}}}`` of one narrated tour; both arms' particle
    filters seeded with ``particle_seed`` (``particles.seed``)."""
    from mapping.config import SemmapConfig
    from mapping.evaluation.map_metrics import evaluate_map
    from mapping.io.truth import read_truth
    from mapping.map_export import semantic_map
    from mapping.pipeline import map_path

    truth = read_truth(tour / "truth.jsonl")
    out: dict[str, dict[str, dict[str, float]]] = {}
    for arm in ARMS:
        out[arm] = {}
        for name, enabled in (("without", False), ("with", True)):
            seeded = {"particles.seed": particle_seed} if particle_seed else {}
            cfg = SemmapConfig().with_overrides(
                {**(overrides if arm == "candidate" else {}), "language.enabled": enabled, **seeded})
            mapper, digest = map_path(tour, config=cfg)
            m = evaluate_map(semantic_map(mapper, input_digest=digest), truth)
            out[arm][name] = {c.category: c.semantic_accuracy for c in m.by_category} | {"_all": m.semantic_accuracy}
    return out


def tour_gain(acc: dict[str, dict[str, float]]) -> float:
    """One tour's language gain: mean over its categories (not ``_all``) of with - without."""
    cats = [c for c in acc["with"] if c != "_all" and c in acc["without"]]
    return float(np.mean([acc["with"][c] - acc["without"][c] for c in cats])) if cats else float("nan")


def set_gain(rows: list[dict], arm: str) -> float:  # type: ignore[type-arg]
    """Grounding's headline over ``rows``: mean over categories of (mean with - mean without) over the tours."""
    cats = sorted({c for r in rows for c in r[arm]["with"] if c != "_all"})
    gains = []
    for c in cats:
        w = [r[arm]["with"][c] for r in rows if c in r[arm]["with"]]
        wo = [r[arm]["without"][c] for r in rows if c in r[arm]["without"]]
        if w and wo:
            gains.append(np.mean(w) - np.mean(wo))
    return float(np.mean(gains)) if gains else float("nan")


def main() -> None:
    from benchmarks.language.common import simulated_tour

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="the candidate's options (default: " + " ".join(CONSEC) + ")")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--tours", type=Path, default=None, help="keep the simulated tours here (reused when present)")
    ap.add_argument("--cache", type=Path, default=None, help="JSON lines of finished tours, reused and appended")
    ap.add_argument("--particle-seed", type=int, default=0,
                    help="both arms' particles.seed (a second draw of the filter)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "paired_language"))
    args = ap.parse_args()
    overrides = config_overrides(args.set or CONSEC)
    done: dict[int, dict] = {}  # type: ignore[type-arg]
    if args.cache and args.cache.exists():
        for line in args.cache.read_text().splitlines():
            r = json.loads(line)
            if r.get("overrides") == overrides and r.get("particle_seed", 0) == args.particle_seed:
                done[r["seed"]] = r
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(args.first, args.first + args.seeds):
            row = done.get(seed)
            if row is None:
                row = {"seed": seed, "overrides": overrides,
                       **({"particle_seed": args.particle_seed} if args.particle_seed else {}),
                       **score_tour(simulated_tour(args.tours or Path(tmp), seed), overrides,
                                    particle_seed=args.particle_seed)}
                for arm in ARMS:
                    row[arm]["gain"] = tour_gain(row[arm])
                    row[arm]["all_without"] = row[arm]["without"]["_all"]
                    row[arm]["all_with"] = row[arm]["with"]["_all"]
                if args.cache:
                    with args.cache.open("a") as f:
                        f.write(json.dumps(row) + "\n")
            rows.append(row)
            print(f"seed {seed}: gain {row['defaults']['gain']:+.3f} -> {row['candidate']['gain']:+.3f}, accuracy "
                  f"without {row['defaults']['all_without']:.3f} -> {row['candidate']['all_without']:.3f}", flush=True)
    summary = {m: paired(rows, m) for m in ("gain", "all_without", "all_with")}
    headline = {arm: set_gain(rows, arm) for arm in ARMS}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_results(out.with_suffix(".json"), {"overrides": overrides, "particle_seed": args.particle_seed,
                                             "seeds": [r["seed"] for r in rows], "language_gain": headline,
                                             "paired": summary, "rows": rows}, indent=1)
    lines = [f"# Language gain paired per tour: defaults vs {', '.join(f'{k} = {v}' for k, v in overrides.items())}, "
             f"10 particles (seed {args.particle_seed}), grounding's tours", "",
             "| seed | gain d | gain c | Δ | accuracy without d / c | with d / c |", "|---|---|---|---|---|---|"]
    for r in rows:
        d, c = r["defaults"], r["candidate"]
        lines.append(f"| {r['seed']} | {d['gain']:+.3f} | {c['gain']:+.3f} | {c['gain'] - d['gain']:+.3f} | "
                     f"{d['all_without']:.3f} / {c['all_without']:.3f} | {d['all_with']:.3f} / {c['all_with']:.3f} |")
    lines += ["", f"Language gain over the {len(rows)} tours (grounding's headline): defaults "
              f"{headline['defaults']:+.4f}, candidate {headline['candidate']:+.4f}.", ""]
    for m, p in summary.items():
        lines.append(f"- {m}, candidate - defaults: mean {p['mean']:+.4f} ± {p['se'] or 0:.4f} (SE), 95 % bootstrap "
                     f"[{p['ci95'][0]:+.4f}, {p['ci95'][1]:+.4f}], min {p['min']:+.4f}, max {p['max']:+.4f}, "  # type: ignore[index]
                     f"better / worse / same {p['better']} / {p['worse']} / {p['same']}")
    write_results(out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
