"""The laser scene classifier on real cluttered scans, leave-one-building-out, and the ship verdict.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.radish_laser_classifier [--scans 300] [--every 1] [--seed 0]
        [--baseline FILE] [--candidate FILE] [--recipe roughened] [--save-folds DIR]

Real labelled scans: every ``--every``-th scan of the Radish corrected logs ``freiburg-079`` and ``freiburg-101``
(furniture, people, glass), labelled with the appearance class (room / hallway / open_area, the simulator's rule)
of the plan room under the registered pose (``radish_registration.json``; :mod:`mapping.semantics.laser_real`).
Simulated labelled scans (``mapping/semantics/laser_training.py``, ``--scans`` per map, ``--seed``): the training
maps exact and with furniture (``*_furnitures.png``), plus a second set roughened by the default
``ScanAugmentation`` (clutter discs, no-return runs, robot-like poses); held-out: the ipa maps of buildings with
no training map, exact (the figure the ship rule guards) and furnished + roughened (cluttered).

Leave-one-building-out: for each real building B, models are retrained without B's simulated maps and scored on
B's real scans and on the simulated held-out maps of buildings none of them trained on (Freiburg79_scan is
dropped when the other real log, freiburg-079, is in training):

- ``sim``: the baseline's recipe — empty plans, exact scans, the baseline's features;
- ``sim+real``: the same plus the other building's real scans;
- ``cluttered``: the candidate's recipe — all features, furnished plans, exact + roughened scans;
- ``cluttered+real``: the same plus the other building's real scans;
- ``cluttered-filled``: the ``cluttered`` recipe on the filled features (``filled:*``: short no-return runs
  interpolated, :func:`mapping.semantics.laser_features.fill_short_misses`);
- ``roughened``: exact scans of the empty plans plus the roughened scans (no exact scans of furnished plans), all
  features; ``roughened+real``: the same plus the other building's real scans;
- ``roughened+wide``: ``roughened`` plus exact and roughened scans of generated floors whose corridors are halls
  6–10 m wide (:func:`mapping.semantics.laser_training.wide_hall_maps`), so "hallway" is not a width.

Each fold model is also scored on the held-out building's scans **cast in its plan** at the same poses, beam
angles and range (:func:`mapping.semantics.laser_real.plan_cast_scans`): accuracy that is low there as well is
the building's geometry (a model that never saw it), not the real sensor or clutter. ``--save-folds DIR`` writes
each fold's ``--recipe`` model as ``DIR/laser_classifier_without_<building>.json`` (for
``radish_segmentation --laser-classifier``: semantic figures of a building its laser model never saw).

Ship rule: the candidate (``--candidate``, default the shipped ``mapping/data/laser_classifier.json``; with
``--save-candidate FILE`` the ``--recipe`` fit here on every training map, no real scans, written to FILE)
against the baseline (``--baseline``, default the shipped file): freiburg-079's real scans are held out from both
and freiburg-101's plans (not its scans) were seen by both. Ship if the candidate is better than the baseline on
every real building, the recipe better than the baseline recipe (``sim``) in every leave-one-building-out fold,
and the candidate not worse by more than 1 point on the simulated held-out maps than the baseline recipe
**retrained here on the same maps** (``sim`` on every training map): the shipped file of 2026-12 trained on the
Intel lab's maps, which no new model may use (issue 19 keeps them an independent check), so comparing a new
model's simulated figure with it would charge the new model for the maps it is not allowed.
Writes ``benchmarks/results/radish_laser_classifier.{json,md}``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from benchmarks.data import data_root
from benchmarks.mapping.radish_common import BUILDINGS, REGISTRATION_JSON, RESULTS, require_data
from benchmarks.provenance import write_results
from mapping.config import SimulationConfig
from mapping.semantics.laser_data import CLASSES, HELD_OUT_MAPS, ScanAugmentation, from_floor
from mapping.semantics.laser_features import FEATURE_NAMES, FILLED, select_features
from mapping.semantics.laser_real import read_registration, real_labelled_scans
from mapping.semantics.laser_training import furnished_held_out, labelled_scans, training_maps, wide_hall_maps
from mapping.semantics.scene_classifier import LinearSceneClassifier, fit_linear_classifier, load_classifier
from mapping.simulation.ipa_floor import ipa_floor

SHIPPED = Path(__file__).resolve().parents[2] / "mapping" / "data" / "laser_classifier.json"
#: Simulated maps of each real building (training-map stems and test-map names).
BUILDING_MAPS = {"freiburg-079": {"Freiburg79_scan"}, "freiburg-101": {"Freiburg101_scan", "training_Fr101"}}
NOT_WORSE_POINTS = 1.0
RECIPES = ("sim", "sim+real", "cluttered", "cluttered+real", "cluttered-filled", "roughened", "roughened+real",
           "roughened+wide")

Set = tuple[np.ndarray, list[str], list[str]]


def base_map(name: str) -> str:
    """``Freiburg101_scan+furniture`` → ``Freiburg101_scan``."""
    return name.split("+", 1)[0]


def subset(s: Set, keep: np.ndarray) -> Set:
    return s[0][keep], [v for v, k in zip(s[1], keep) if k], [v for v, k in zip(s[2], keep) if k]


def scores(clf: LinearSceneClassifier, x: np.ndarray, y: list[str], cats: list[str] | None = None) -> dict[str, object]:
    pred = clf.predict(select_features(x, clf.feature_names))
    ok = np.array([a == b for a, b in zip(pred, y)])
    out: dict[str, object] = {
        "scans": len(y), "accuracy": float(ok.mean()),
        "room_vs_hallway": float(np.mean([(a == "hallway") == (b == "hallway") for a, b in zip(pred, y)])),
        "by_class": {c: float(ok[[t == c for t in y]].mean()) for c in CLASSES if c in y},
        "class_counts": {c: y.count(c) for c in CLASSES if c in y},
    }
    if cats is not None:
        out["by_category"] = {c: float(ok[[t == c for t in cats]].mean()) for c in sorted(set(cats))}
        out["category_counts"] = {c: cats.count(c) for c in sorted(set(cats))}
    return out


def pct(v: object) -> str:
    return "–" if v is None else f"{100 * float(v):.1f}"  # type: ignore[arg-type]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scans", type=int, default=300, help="simulated scans per map")
    ap.add_argument("--every", type=int, default=1, help="use every N-th real scan")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--registration", type=Path, default=REGISTRATION_JSON)
    ap.add_argument("--baseline", type=Path, default=SHIPPED, help="the model to beat")
    ap.add_argument("--candidate", type=Path, default=SHIPPED, help="the model that would ship")
    ap.add_argument("--recipe", choices=RECIPES[1:], default="roughened+wide", help="the candidate's recipe")
    ap.add_argument("--save-folds", type=Path, default=None, help="write each fold's --recipe model here")
    ap.add_argument("--save-candidate", type=Path, default=None,
                    help="fit --recipe on every training map (no real scans), write it here and judge it")
    args = ap.parse_args()
    require_data()
    if not args.registration.is_file():
        raise SystemExit(f"{args.registration}: run python -m benchmarks.mapping.radish_registration first")
    data = data_root()
    real: dict[str, Set] = {}
    cast: dict[str, Set] = {}
    for t in read_registration(args.registration, list(BUILDINGS)):
        x, y, c = real_labelled_scans(data, t, filled=True)
        real[t.log] = (x[:: args.every], y[:: args.every], c[:: args.every])
        x, y, c = real_labelled_scans(data, t, plan_cast=True, filled=True)
        cast[t.log] = (x[:: args.every], y[:: args.every], c[:: args.every])
    cfg = SimulationConfig()
    rng = np.random.default_rng(args.seed)
    train = training_maps(data, generated_seeds=range(100, 106), furniture=True)
    exact = labelled_scans(train, per_map=args.scans, config=cfg, rng=rng, filled=True)
    rough = labelled_scans(train, per_map=args.scans, config=cfg, rng=rng, augment=ScanAugmentation(),
                           filled=True)
    test = labelled_scans([from_floor(ipa_floor(n, data_dir=data)) for n in HELD_OUT_MAPS], per_map=args.scans,
                          config=cfg, rng=rng, filled=True)
    test_clutter = labelled_scans(furnished_held_out(data), per_map=args.scans, config=cfg, rng=rng,
                                  augment=ScanAugmentation(), filled=True)
    # Drawn after the held-out scans, so every figure of the other recipes is the same as without them.
    wide = wide_hall_maps()
    wide_sets = [labelled_scans(wide, per_map=args.scans, config=cfg, rng=rng, filled=True),
                 labelled_scans(wide, per_map=args.scans, config=cfg, rng=rng, augment=ScanAugmentation(),
                                filled=True)]
    baseline = load_classifier(args.baseline)
    empty = np.array(["+" not in n for n in exact[2]])

    def fit(sets: list[Set], names: list[str]) -> LinearSceneClassifier:
        x = select_features(np.vstack([s[0] for s in sets]), names)
        return fit_linear_classifier(x, [v for s in sets for v in s[1]], kind="laser", classes=list(CLASSES),
                                     feature_names=names)

    folds = []
    for held in BUILDINGS:
        other = [n for n in BUILDINGS if n != held]
        out = lambda s: subset(s, np.array([base_map(m) not in BUILDING_MAPS[held] for m in s[2]]))  # noqa: E731
        sim_sets, clutter_sets = [out(subset(exact, empty))], [out(exact), out(rough)]
        rough_sets = sim_sets + [out(rough)]
        real_sets = [real[o] for o in other]
        filled = [FILLED + n for n in FEATURE_NAMES]
        models = {"sim": fit(sim_sets, baseline.feature_names),
                  "sim+real": fit(sim_sets + real_sets, baseline.feature_names),
                  "cluttered": fit(clutter_sets, list(FEATURE_NAMES)),
                  "cluttered+real": fit(clutter_sets + real_sets, list(FEATURE_NAMES)),
                  "cluttered-filled": fit(clutter_sets, filled),
                  "roughened": fit(rough_sets, list(FEATURE_NAMES)),
                  "roughened+real": fit(rough_sets + real_sets, list(FEATURE_NAMES)),
                  "roughened+wide": fit(rough_sets + wide_sets, list(FEATURE_NAMES))}
        if args.save_folds is not None:
            args.save_folds.mkdir(parents=True, exist_ok=True)
            meta = {"recipe": args.recipe, "held_out_building": held,
                    "trained_on": sorted(set(map(base_map, out(exact)[2])))
                    + [f"{o} (real)" for o in other if args.recipe.endswith("+real")]
                    + ([m.name for m in wide] if args.recipe.endswith("+wide") else []),
                    "scans_per_map": args.scans, "seed": args.seed,
                    "command": f"python -m benchmarks.mapping.radish_laser_classifier --scans {args.scans} "
                               f"--seed {args.seed} --recipe {args.recipe} --save-folds {args.save_folds}"}
            models[args.recipe].model_copy(update={"meta": meta}).save(
                args.save_folds / f"laser_classifier_without_{held}.json")
        seen = set().union(*(BUILDING_MAPS[o] for o in other))
        # Every model is scored on the maps none of the four trained on (the +real ones saw the other building).
        t_sim = subset(test, np.array([m not in seen for m in test[2]]))
        t_clu = subset(test_clutter, np.array([base_map(m) not in seen for m in test_clutter[2]]))
        fold = {"held_out": held, "trained_real": other, "sim_test_maps": sorted(set(t_sim[2])),
                "real_train_scans": int(sum(len(s[1]) for s in real_sets)),
                "real": {k: scores(m, real[held][0], real[held][1], real[held][2]) for k, m in models.items()},
                "plan_cast": {k: scores(m, cast[held][0], cast[held][1], cast[held][2]) for k, m in models.items()},
                "simulated": {k: scores(m, t_sim[0], t_sim[1]) for k, m in models.items()},
                "simulated_cluttered": {k: scores(m, t_clu[0], t_clu[1]) for k, m in models.items()}}
        folds.append(fold)
        print({"held_out": held, **{k: (round(v["accuracy"], 3), round(fold["simulated"][k]["accuracy"], 3))
                                    for k, v in fold["real"].items()}}, flush=True)
    all_rough = [subset(exact, empty), rough] + (wide_sets if args.recipe.endswith("+wide") else [])
    if args.save_candidate is not None:
        if args.recipe not in ("roughened", "roughened+wide"):
            raise SystemExit("--save-candidate: only the roughened recipes (a +real one would hold no building out)")
        candidate = fit(all_rough, list(FEATURE_NAMES)).model_copy(update={"meta": {
            "recipe": args.recipe, "trained_on": sorted(set(map(base_map, exact[2])))
            + ([m.name for m in wide] if args.recipe.endswith("+wide") else []),
            "scans_per_map": args.scans, "seed": args.seed,
            "command": f"python -m benchmarks.mapping.radish_laser_classifier --scans {args.scans} --seed {args.seed} "
                       f"--recipe {args.recipe} --save-candidate {args.save_candidate}"}})
        candidate.save(args.save_candidate)
    else:
        candidate = load_classifier(args.candidate)
    # The baseline recipe retrained on the same maps as the candidate (no Intel lab maps): the simulated yardstick.
    retrained = fit([subset(exact, empty)], baseline.feature_names)
    shipped_rows = {
        k: {"real": {b: scores(m, *real[b]) for b in BUILDINGS}, "simulated": scores(m, test[0], test[1]),
            "simulated_cluttered": scores(m, test_clutter[0], test_clutter[1])}
        for k, m in (("baseline", baseline), ("baseline recipe retrained", retrained), ("candidate", candidate))}
    acc = lambda row: float(row["accuracy"])  # noqa: E731
    better_real = all(acc(shipped_rows["candidate"]["real"][b]) > acc(shipped_rows["baseline"]["real"][b])
                      for b in BUILDINGS)
    better_lobo = all(acc(f["real"][args.recipe]) > acc(f["real"]["sim"]) for f in folds)
    sim_delta = 100 * (acc(shipped_rows["candidate"]["simulated"])
                       - acc(shipped_rows["baseline recipe retrained"]["simulated"]))
    verdict = {"candidate_better_on_every_real_building": better_real,
               "recipe_better_in_every_held_out_fold": better_lobo,
               "simulated_held_out_delta_points": sim_delta,
               "not_worse_on_simulated_held_out": sim_delta >= -NOT_WORSE_POINTS,
               "ship": better_real and better_lobo and sim_delta >= -NOT_WORSE_POINTS}
    write_results(RESULTS / "radish_laser_classifier.json",
                  {"scans_per_map": args.scans, "real_every": args.every, "seed": args.seed,
                   "baseline": str(args.baseline), "candidate": str(args.save_candidate or args.candidate),
                   "recipe": args.recipe,
                   "baseline_meta": baseline.meta, "candidate_meta": candidate.meta, "models": shipped_rows,
                   "folds": folds, "verdict": verdict, "not_worse_points": NOT_WORSE_POINTS})
    write_results(RESULTS / "radish_laser_classifier.md", report(args, folds, shipped_rows, verdict))
    print(report(args, folds, shipped_rows, verdict))


def report(args: argparse.Namespace, folds: list[dict], models: dict[str, dict], verdict: dict[str, object]) -> str:
    every = "every scan" if args.every == 1 else f"every {args.every}th scan"
    lines = [
        "# Laser scene classifier on real scans, leave-one-building-out", "",
        f"Real scans: {every} of each Radish corrected log, labelled by the registered plan (room appearance by "
        f"the simulator's rule). Simulated: {args.scans} scans per map, seed {args.seed}; held-out maps exact "
        "(`simulated`) and furnished + roughened (`cluttered`). Accuracy in % (3 classes: room / hallway / "
        "open_area).", "",
        f"## Baseline vs candidate (`{args.baseline.name}` vs `{(args.save_candidate or args.candidate).name}`)", "",
        "freiburg-079 is held out from both; freiburg-101's plans, not its scans, were seen by both. `baseline "
        "recipe retrained`: the baseline's recipe (`sim`) fit here on the candidate's maps (no Intel lab maps), "
        "the yardstick of the simulated rule.", "",
        "| model | building | real scans | real accuracy | room | hallway | open_area | real room-vs-hallway |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for k, row in models.items():
        for b, r in row["real"].items():
            bc = r["by_class"]
            lines.append(f"| {k} | {b} | {r['scans']} | {pct(r['accuracy'])} | {pct(bc.get('room'))} "
                         f"| {pct(bc.get('hallway'))} | {pct(bc.get('open_area'))} | {pct(r['room_vs_hallway'])} |")
    lines += ["", "| model | simulated held-out accuracy | room-vs-hallway | cluttered held-out accuracy | "
              "room-vs-hallway |", "|---|---|---|---|---|"]
    for k, row in models.items():
        s, c = row["simulated"], row["simulated_cluttered"]
        lines.append(f"| {k} | {pct(s['accuracy'])} | {pct(s['room_vs_hallway'])} | {pct(c['accuracy'])} "
                     f"| {pct(c['room_vs_hallway'])} |")
    cats = sorted({c for row in models.values() for r in row["real"].values() for c in r["by_category"]})
    lines += ["", "Real accuracy by room category of the scan's plan room (%, scans in brackets):", "",
              "| model | building | " + " | ".join(cats) + " |", "|---|---|" + "---|" * len(cats)]
    for k, row in models.items():
        for b, r in row["real"].items():
            cells = [f"{pct(r['by_category'][c])} ({r['category_counts'][c]})" if c in r["by_category"] else "–"
                     for c in cats]
            lines.append(f"| {k} | {b} | " + " | ".join(cells) + " |")
    lines += ["", "## Leave-one-building-out recipes", "",
              "| held-out building | recipe | real accuracy | room | hallway | open_area | real room-vs-hallway "
              "| simulated held-out | cluttered held-out |", "|---|---|---|---|---|---|---|---|---|"]
    for f in folds:
        for k in RECIPES:
            r, s, c = f["real"][k], f["simulated"][k], f["simulated_cluttered"][k]
            bc = r["by_class"]
            lines.append(f"| {f['held_out']} | {k} | {pct(r['accuracy'])} | {pct(bc.get('room'))} "
                         f"| {pct(bc.get('hallway'))} | {pct(bc.get('open_area'))} | {pct(r['room_vs_hallway'])} "
                         f"| {pct(s['accuracy'])} | {pct(c['accuracy'])} |")
    cats = sorted({c for f in folds for c in f["real"]["sim"]["by_category"]})
    lines += ["", "| held-out building | recipe | " + " | ".join(cats) + " |", "|---|---|" + "---|" * len(cats)]
    for f in folds:
        for k in RECIPES:
            r = f["real"][k]
            cells = [f"{pct(r['by_category'][c])} ({r['category_counts'][c]})" if c in r["by_category"] else "–"
                     for c in cats]
            lines.append(f"| {f['held_out']} | {k} | " + " | ".join(cells) + " |")
    lines += ["", "The held-out building's scans cast in its plan at the same poses (no clutter, no failed returns: "
              "what the building's geometry alone asks of a model that never saw it), accuracy % real → plan-cast:", "",
              "| held-out building | recipe | all | room | hallway | open_area |", "|---|---|---|---|---|---|"]
    for f in folds:
        for k in RECIPES:
            r, c = f["real"][k], f["plan_cast"][k]
            cells = [f"{pct(r['by_class'].get(x))} → {pct(c['by_class'].get(x))}" if x in r["by_class"] else "–"
                     for x in CLASSES]
            lines.append(f"| {f['held_out']} | {k} | {pct(r['accuracy'])} → {pct(c['accuracy'])} | " + " | ".join(cells) + " |")
    lines += ["", "Verdict: candidate better on every real building: "
              f"{verdict['candidate_better_on_every_real_building']}; "
              f"candidate recipe (`{args.recipe}`) better than the baseline recipe in every held-out fold: "
              f"{verdict['recipe_better_in_every_held_out_fold']}; simulated held-out "
              f"{float(verdict['simulated_held_out_delta_points']):+.1f} points against the baseline recipe retrained "
              f"(allowed −{NOT_WORSE_POINTS:g}); "
              f"ship: {verdict['ship']}."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
