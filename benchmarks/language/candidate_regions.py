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
import tempfile
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import numpy as np
from PIL import Image

from benchmarks.language import grounding
from benchmarks.language.common import simulated_tour
from benchmarks.provenance import RESULTS, write_results
from mapping.candidate_regions import candidate_beliefs
from mapping.config import LanguageConfig, SemmapConfig
from mapping.io.truth import read_truth
from mapping.pipeline import map_path

OUT = RESULTS / "language_candidate_regions.json"
OPTION = {"candidate_regions": True}


def _room_of(tour: Path) -> Callable[[tuple[float, float]], str | None]:
    """Truth-frame point → the id of the true room under it (None on walls), from the tour's floor and rooms image."""
    floor = json.loads((tour / "floor.json").read_text())
    rooms = np.asarray(Image.open(tour / "rooms.png")).astype(np.int32) - 1
    res, (h, w) = float(floor["resolution"]), rooms.shape
    tx, ty, tt = floor["truth_frame_in_map"]

    def room(xy: tuple[float, float]) -> str | None:
        x = tx + np.cos(tt) * xy[0] - np.sin(tt) * xy[1]
        y = ty + np.sin(tt) * xy[0] + np.cos(tt) * xy[1]
        r, c = int(np.floor(h - y / res)), int(np.floor(x / res))
        return floor["rooms"][rooms[r, c]]["id"] if 0 <= r < h and 0 <= c < w and rooms[r, c] >= 0 else None

    return room


def to_truth(est: np.ndarray, true: np.ndarray, xy: tuple[float, float], *, near: float = 8.0) -> tuple[float, float]:
    """Map-frame point ``xy`` in the truth frame: the rigid transform that best fits the estimated node positions
    ``est`` onto their true ones ``true`` (least squares), from the nodes within ``near`` metres of it (at least 5:
    the nearest 5), so the drift of far parts of the map does not move it."""
    d = np.hypot(*(est - np.asarray(xy)).T)
    pick = d <= near if (d <= near).sum() >= 5 else np.argsort(d)[:5]
    a, b = est[pick], true[pick]
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    rot = (u @ np.diag([1.0, np.sign(np.linalg.det(u @ vt))]) @ vt).T
    out = rot @ (np.asarray(xy) - ca) + cb
    return float(out[0]), float(out[1])


def unentered(mapper, tour: Path) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """The Fig. 8 cases whose referent the robot never entered (no node: the grounding benchmark leaves them out),
    on the ML particle after the final re-grounding: how many, how many the clause gave most of its mass to the
    candidate region lying in the true referent room (P(Φ = 1) at least ``abstain_below``), and the clause mass put on
    mapped regions (every one of them wrong) and on candidates (Σ P(Φ = 1))."""
    lines = [json.loads(x) for x in (tour / "narration_truth.jsonl").read_text().splitlines() if x.strip()]
    labelled = {ln["referent"] for ln in lines if ln["kind"] == "egocentric"}
    truth = read_truth(tour / "truth.jsonl")
    entered = {truth.at(n.t).region for n in mapper.nodes}
    room = _room_of(tour)
    p = mapper.ml_particle()
    est = p.est[: len(mapper.nodes), :2]
    true = np.array([[truth.at(n.t).x, truth.at(n.t).y] for n in mapper.nodes])
    floor = mapper.config.language.abstain_below
    out = {"cases": 0, "candidate_in_referent_first": 0, "mass_on_mapped_regions": 0.0, "mass_on_candidates": 0.0,
           "mass_on_referent_candidate": 0.0, "referent_has_candidate": 0, "candidate_named_label_first": 0}
    # Each candidate's own label belief (candidate_beliefs) and the true room under its centroid.
    beliefs = candidate_beliefs(p, mapper.narration) if mapper.narration is not None else []
    labels = tuple(p.semantics.labels)
    in_room = [room(to_truth(est, true, b.region.centroid)) for b in beliefs]
    for i, ln in enumerate(lines):
        if ln["kind"] != "allocentric" or ln["frame"] != "map" or any(lm in labelled for lm in ln["landmarks"]):
            continue
        if ln["referent"] in entered:
            continue
        out["cases"] += 1
        heard = mapper.narration.heard.get(f"utterance:{i}") if mapper.narration is not None else None
        groundings = heard.groundings.get(p.id, []) if heard is not None else []
        best: tuple[float, str | None] = (0.0, None)
        for g in groundings:
            out["mass_on_mapped_regions"] += sum(g.regions.values())
            best = max([best, *((r, "mapped") for r in g.regions.values())], key=lambda b: b[0])
            for cand, rho in g.candidates:
                hit = room(to_truth(est, true, cand.centroid)) == ln["referent"]
                out["mass_on_candidates"] += rho
                out["mass_on_referent_candidate"] += rho if hit else 0.0
                if rho > best[0]:
                    best = (rho, "referent" if hit else "other")
        out["candidate_in_referent_first"] += int(best[1] == "referent" and best[0] >= floor)
        # Fig. 8 counted on the candidate: the referent room's candidate holds the named label first.
        mine = [b for b, r in zip(beliefs, in_room) if r == ln["referent"]]
        out["referent_has_candidate"] += int(bool(mine))
        out["candidate_named_label_first"] += int(any(labels[int(np.argmax(b.label))] == ln["referent_label"]
                                                      for b in mine))
    return out


def map_seed(seed: int, tour_dir: Path, language: dict, without: dict | None) -> dict:
    """One tour mapped with ``language`` (and without language unless ``without`` is given), in the shape
    ``grounding.pool`` and ``grounding.compare`` read, with the unentered referents' figures (:func:`unentered`)."""
    tour = simulated_tour(tour_dir, seed)
    table: dict = {"with": {}, "without": without or {}}
    for name, enabled in (("without", False),) * (without is None) + (("with", True),):
        base = SemmapConfig()
        cfg = base.model_copy(update={"language": LanguageConfig(enabled=enabled, **language)})
        mapper, digest = map_path(tour, config=cfg)
        for c, v in grounding._by_category(mapper, digest, tour).items():
            table[name][c] = {"mean": v, "tours": 1, "per_tour": {str(seed): v}}
        if enabled:
            grounding.CASES.clear()  # the grounding benchmark's module-level record of Fig. 8 cases
            grounding._fig8(mapper, tour, record="as_mapped")
            cases = list(grounding.CASES)
            grounding.CASES.clear()
            never = unentered(mapper, tour)
    print(f"seed {seed} {language}: with {table['with']['_all']['mean']:.3f}", flush=True)
    return {"seeds": [seed], "language_overrides": language, "semantic_accuracy": table, "fig8_cases": cases,
            "unentered": {str(seed): never}}


def run(seed: int, tour_dir: Path, without: dict | None, option: dict = OPTION) -> tuple[dict, dict]:
    """(before, after) on one seed, the after run (language ``option``) reusing the before's without column (or
    both ``without``)."""
    before = map_seed(seed, tour_dir, {}, without)
    after = map_seed(seed, tour_dir, option, before["semantic_accuracy"]["without"])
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


def summary(before: dict, after: dict, unentered_cases: tuple[dict, dict] | None = None) -> dict:
    """Before/after of one seed set: per seed, totals, the paired change with intervals and the default rule."""
    b, a = per_seed(before), per_seed(after)
    if unentered_cases is not None:
        for seeds, key in ((b, 0), (a, 1)):
            for seed, v in seeds.items():
                v["unentered"] = unentered_cases[key][seed]
    fig8 = {k: (sum(int(v["fig8_named_first"]) for v in d.values()), sum(int(v["fig8_mapped"]) for v in d.values()))
            for k, d in (("before", b), ("after", a))}
    change = grounding.compare(before, after)
    gain_ci = change["mean_gain_change_ci95"]
    total = {k: {f: sum(v[f] for v in (u or {}).values()) for f in next(iter((u or {"": {}}).values()))}
             for k, u in zip(("before", "after"), unentered_cases or (None, None))}
    return {
        "seeds": before["seeds"],
        "unentered_referents": total,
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
    lines += ["", "Fig. 8 cases whose referent was never entered (left out of the count above), after the option: the "
              "candidate in the referent room gets most of the clause's mass (P(Φ=1) ≥ abstain_below); clause mass "
              "(Σ P(Φ=1)) on mapped regions (all wrong for these cases) before → after, and on the referent's candidate.",
              " Then how many referent rooms have a candidate in the ML map, and how many of those candidates hold "
              "the named label first in their own belief (Fig. 8 counted on candidates).",
              "", "| seeds | cases | candidate in referent first | mass on mapped regions | mass on referent candidate / "
              "all candidates | referent has a candidate | its candidate names the label first |",
              "|---|---|---|---|---|---|---|"]
    for s in sets:
        u = s["unentered_referents"]
        if u["after"]:
            lines.append(f"| {s['seeds'][0]}–{s['seeds'][-1]} | {u['after']['cases']} | "
                         f"{u['after']['candidate_in_referent_first']} | {u['before']['mass_on_mapped_regions']:.2f} → "
                         f"{u['after']['mass_on_mapped_regions']:.2f} | {u['after']['mass_on_referent_candidate']:.2f} / "
                         f"{u['after']['mass_on_candidates']:.2f} | {u['after'].get('referent_has_candidate', '–')} | "
                         f"{u['after'].get('candidate_named_label_first', '–')} |")
    lines += ["", "Per seed (gain in points; Fig. 8 named first / mapped; unentered referents: candidate first / cases), "
              "before → after:", "", "| seed | gain | Fig. 8 | unentered |", "|---|---|---|---|"]
    for s in sets:
        for seed, v in s["per_seed"].items():
            b, a = v["before"], v["after"]
            ua = a.get("unentered", {})
            lines.append(f"| {seed} | {b['gain_points']:+.1f} → {a['gain_points']:+.1f} | {b['fig8_named_first']}/"
                         f"{b['fig8_mapped']} → {a['fig8_named_first']}/{a['fig8_mapped']} | "
                         f"{ua.get('candidate_in_referent_first', 0)}/{ua.get('cases', 0)} |")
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
    ap.add_argument("--separate", action="store_true",
                    help="after = candidate_regions with candidate_separate (the mapped regions' factors unchanged)")
    args = ap.parse_args()
    option = {**OPTION, "candidate_separate": True} if args.separate else OPTION
    without = None
    if args.without_from is not None:
        without = json.loads(args.without_from.read_text())["semantic_accuracy"]["without"]
        absent = [s for s in range(args.first, args.first + args.seeds) if str(s) not in without["_all"]["per_tour"]]
        if absent:
            raise SystemExit(f"--without-from {args.without_from}: no without-language values for seeds {absent}")
    befores: list[dict] = []
    afters: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(args.first, args.first + args.seeds):
            b, a = run(seed, args.tours or Path(tmp), without, option)
            befores.append(b)
            afters.append(a)
            never = ({k: v for r in befores for k, v in r["unentered"].items()},
                     {k: v for r in afters for k, v in r["unentered"].items()})
            sets = [summary(grounding.pool(befores), grounding.pool(afters), never)]
            payload = {"option": option, "without_from": str(args.without_from) if args.without_from else None,
                       "seeds_done": len(befores), "seed_sets": sets}
            write_results(args.out, payload, sys.argv)
            write_results(args.out.with_suffix(".md"), markdown(sets), sys.argv)
            print(markdown(sets), flush=True)

if __name__ == "__main__":
    main()
