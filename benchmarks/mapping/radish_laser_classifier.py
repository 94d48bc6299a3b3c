"""The laser scene classifier on real cluttered scans, and retrained with them, leave-one-building-out.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.radish_laser_classifier [--scans 300] [--every 3] [--seed 0]

Real labelled scans: every ``--every``-th scan of the Radish corrected logs ``freiburg-079`` and ``freiburg-101``
(furniture, people, glass), labelled with the appearance class (room / hallway / open_area, the simulator's rule)
of the plan room under the registered pose (``radish_registration.json``; plans at the fitted m/px). Features
as the mapper computes them on a node's scan. Simulated labelled scans: ``semmap train-laser``'s training and
held-out sets (``mapping/semantics/laser_training.py``, ``--scans`` per map, ``--seed``).

For each real building B held out, three models are scored on B's real scans and on the simulated held-out
maps of buildings no model in the comparison trained on (Freiburg79_scan is dropped when the other real log,
freiburg-079, is in training):

- ``shipped``: ``mapping/data/laser_classifier.json`` (note: it trained on simulated scans of Freiburg101's plans);
- ``sim``: retrained on the simulated training set without B's maps (the simulated-only LOBO baseline);
- ``sim+real``: the same plus the other building's real scans.

Reports overall accuracy and accuracy per true class and per room category. The mixed model would replace the
shipped one only if it beats it on every held-out real building and is within 1 point of it (or better) on
the simulated held-out maps; the verdict is printed and written, the model file is not touched here.
Writes ``benchmarks/results/radish_laser_classifier.{json,md}``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from benchmarks.data import data_root
from benchmarks.mapping.radish_common import BUILDINGS, REGISTRATION_JSON, RESULTS, load_log, require_data, transform_from_json
from benchmarks.provenance import read_results, write_results
from mapping.config import SimulationConfig
from mapping.evaluation.plan_registration import plan_truth
from mapping.semantics.builtin import default_laser_classifier
from mapping.semantics.laser_data import CLASSES, HELD_OUT_MAPS, from_floor
from mapping.semantics.laser_features import FEATURE_NAMES, scan_features
from mapping.semantics.laser_training import labelled_scans, training_maps
from mapping.semantics.scene_classifier import LinearSceneClassifier, fit_linear_classifier
from mapping.simulation.ipa_floor import ipa_floor

#: Simulated maps of each real building (training-map stems and test-map names).
BUILDING_MAPS = {"freiburg-079": {"Freiburg79_scan"}, "freiburg-101": {"Freiburg101_scan", "training_Fr101"}}
NOT_WORSE_POINTS = 1.0


def real_scans(name: str, transforms: dict[str, object], every: int) -> tuple[np.ndarray, list[str], list[str]]:
    """Features, appearance classes and room categories of every ``every``-th scan of a real log."""
    log = load_log(name)
    tr = transforms[name]
    floor = ipa_floor(log.plan, resolution=tr.resolution)  # type: ignore[attr-defined]
    scans = log.scans[::every]
    records = plan_truth(scans, floor, tr)  # type: ignore[arg-type]
    rooms = {r.id: r for r in floor.rooms}
    x = np.array([scan_features(s.ranges, s.angles(), range_max=s.range_max) for s, _ in scans])
    return x, [rooms[r.region].appearance for r in records], [r.category for r in records]


def scores(clf: LinearSceneClassifier, x: np.ndarray, y: list[str], cats: list[str] | None = None) -> dict[str, object]:
    pred = clf.predict(x)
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
    ap.add_argument("--every", type=int, default=3, help="use every N-th real scan")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--registration", type=Path, default=REGISTRATION_JSON)
    args = ap.parse_args()
    require_data()
    if not args.registration.is_file():
        raise SystemExit(f"{args.registration}: run python -m benchmarks.mapping.radish_registration first")
    trs = {r["log"]: transform_from_json(r) for r in read_results(args.registration)}
    real = {n: real_scans(n, trs, args.every) for n in BUILDINGS}  # type: ignore[arg-type]
    cfg = SimulationConfig()
    rng = np.random.default_rng(args.seed)
    data = data_root()
    train = training_maps(data, generated_seeds=range(100, 106))
    xs, ys, ns = labelled_scans(train, per_map=args.scans, config=cfg, rng=rng)
    test = [from_floor(ipa_floor(n, data_dir=data)) for n in HELD_OUT_MAPS]
    xt, yt, nt = labelled_scans(test, per_map=args.scans, config=cfg, rng=rng)
    shipped = default_laser_classifier()

    def fit(x: np.ndarray, y: list[str]) -> LinearSceneClassifier:
        return fit_linear_classifier(x, y, kind="laser", classes=list(CLASSES), feature_names=list(FEATURE_NAMES))

    folds = []
    for held in BUILDINGS:
        other = [n for n in BUILDINGS if n != held]
        keep = np.array([m not in BUILDING_MAPS[held] for m in ns])
        x_sim, y_sim = xs[keep], [y for y, k in zip(ys, keep) if k]
        x_mix = np.vstack([x_sim, *(real[o][0] for o in other)])
        y_mix = y_sim + [c for o in other for c in real[o][1]]
        models = {"shipped": shipped, "sim": fit(x_sim, y_sim), "sim+real": fit(x_mix, y_mix)}
        seen = set().union(*(BUILDING_MAPS[o] for o in other))
        tmask = np.array([m not in seen for m in nt])
        x_t, y_t = xt[tmask], [y for y, k in zip(yt, tmask) if k]
        fold = {"held_out": held, "trained_real": other, "sim_train_scans": int(keep.sum()),
                "real_train_scans": int(sum(len(real[o][1]) for o in other)),
                "sim_test_maps": sorted({m for m, k in zip(nt, tmask) if k}),
                "real": {k: scores(m, real[held][0], real[held][1], real[held][2]) for k, m in models.items()},
                "simulated": {k: scores(m, x_t, y_t) for k, m in models.items()}}
        folds.append(fold)
        print({"held_out": held, **{k: (v["accuracy"], fold["simulated"][k]["accuracy"]) for k, v in fold["real"].items()}},
              flush=True)
    better_real = all(f["real"]["sim+real"]["accuracy"] > f["real"]["shipped"]["accuracy"] for f in folds)
    not_worse_sim = all(100 * (f["simulated"]["sim+real"]["accuracy"] - f["simulated"]["shipped"]["accuracy"])
                        >= -NOT_WORSE_POINTS for f in folds)
    verdict = {"better_on_every_held_out_real_building": better_real,
               "not_worse_on_simulated_held_out": not_worse_sim, "ship": better_real and not_worse_sim}
    write_results(RESULTS / "radish_laser_classifier.json",
                  {"scans_per_map": args.scans, "real_every": args.every, "seed": args.seed, "folds": folds,
                   "verdict": verdict, "not_worse_points": NOT_WORSE_POINTS})
    lines = [
        "# Laser scene classifier on real scans, leave-one-building-out", "",
        f"Real scans: every {args.every}th scan of each Radish corrected log, labelled by the registered plan "
        "(room appearance by the simulator's rule). Simulated: `semmap train-laser`'s sets, "
        f"{args.scans} scans per map, seed {args.seed}. Accuracy in % (3 classes: room / hallway / open_area).", "",
        "| held-out building | model | real scans | real accuracy | room | hallway | open_area | real room-vs-hallway "
        "| simulated held-out accuracy | simulated room-vs-hallway |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for f in folds:
        for k in ("shipped", "sim", "sim+real"):
            r, s = f["real"][k], f["simulated"][k]
            bc = r["by_class"]
            lines.append(f"| {f['held_out']} | {k} | {r['scans']} | {pct(r['accuracy'])} | {pct(bc.get('room'))} "
                         f"| {pct(bc.get('hallway'))} | {pct(bc.get('open_area'))} | {pct(r['room_vs_hallway'])} "
                         f"| {pct(s['accuracy'])} | {pct(s['room_vs_hallway'])} |")
    lines += ["", "Real accuracy by room category of the scan's plan room (%, scans in brackets):", "",
              "| held-out building | model | " + " | ".join(sorted({c for f in folds for c in f['real']['shipped']['by_category']}))
              + " |"]
    cats = sorted({c for f in folds for c in f["real"]["shipped"]["by_category"]})
    lines.append("|---|---|" + "---|" * len(cats))
    for f in folds:
        for k in ("shipped", "sim", "sim+real"):
            r = f["real"][k]
            cells = [f"{pct(r['by_category'][c])} ({r['category_counts'][c]})" if c in r["by_category"] else "–" for c in cats]
            lines.append(f"| {f['held_out']} | {k} | " + " | ".join(cells) + " |")
    lines += ["", f"Verdict: better on every held-out real building: {better_real}; not worse than the shipped model on "
              f"the simulated held-out maps (within {NOT_WORSE_POINTS:g} point): {not_worse_sim}; "
              f"ship: {verdict['ship']}.",
              "The shipped model trained on simulated scans of Freiburg101's plans, so its freiburg-101 row is not "
              "building-held-out; `sim` is."]
    write_results(RESULTS / "radish_laser_classifier.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
