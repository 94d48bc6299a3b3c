"""The laser scene classifier on wider lasers: a model per field of view against field-of-view-invariant features.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.laser_fov [--fovs 180,270,360] [--scans 100] [--seed 1]

Simulated labelled scans of the held-out ipa maps (``HELD_OUT_MAPS``: buildings with no training map, the varied
test bed's among them; ``--scans`` per map, poses drawn with ``--seed``, 1 by default so they differ from the
training draw) with the simulator's laser at each field of view (one beam per degree,
:func:`mapping.semantics.laser_training.fov_laser`). Each field of view is scored three ways:

- ``shipped, full scan``: the 180° model on the whole scan (what the mapper did before the per-field-of-view models);
- ``shipped, front 180°``: the 180° model on the scan's front 180° sector (field-of-view-invariant features);
- ``nearest model``: the shipped model nearest the scan's angular extent (``mapping.semantics.builtin``, the mapper's
  choice).

Reported: three-class accuracy, room vs hallway, recall per class, and the worst map. Writes
``benchmarks/results/laser_fov.{json,md}``.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from benchmarks.cli import int_ranges
from benchmarks.data import data_root
from benchmarks.provenance import RESULTS, write_results
from mapping.config import SimulationConfig
from mapping.semantics.builtin import default_laser_classifier, laser_model_for, nearest_fov, scan_fov_deg
from mapping.semantics.laser_data import CLASSES, HELD_OUT_MAPS, from_floor, sample_scans
from mapping.semantics.laser_features import model_features
from mapping.semantics.laser_training import fov_laser, room_vs_hallway
from mapping.semantics.scene_classifier import LinearSceneClassifier
from mapping.simulation.ipa_floor import ipa_floor

WAYS = ("shipped, full scan", "shipped, front 180°", "nearest model")


def _predict(clf: LinearSceneClassifier, ranges: np.ndarray, angles: np.ndarray, range_max: float) -> list[str]:
    x = np.stack([model_features(r, angles, range_max=range_max, names=clf.feature_names) for r in ranges])
    return clf.predict(x)


def score(truth: list[str], pred: list[str], maps: list[str]) -> dict[str, Any]:
    t, p = np.array(truth), np.array(pred)
    per_map = {m: float(np.mean(t[np.array(maps) == m] == p[np.array(maps) == m])) for m in dict.fromkeys(maps)}
    worst = min(per_map, key=per_map.__getitem__)
    return {"accuracy": float(np.mean(t == p)), "room_vs_hallway": room_vs_hallway(truth, pred),
            "recall": {c: float(np.mean(p[t == c] == c)) if (t == c).any() else None for c in CLASSES},
            "per_map": per_map, "worst_map": {"map": worst, "value": per_map[worst]}}


def run(fov: float, *, scans: int, seed: int) -> dict[str, Any]:
    cfg = fov_laser(SimulationConfig(), fov)
    rng = np.random.default_rng(seed)
    shipped = default_laser_classifier()
    truth: list[str] = []
    maps: list[str] = []
    preds: dict[str, list[str]] = {w: [] for w in WAYS}
    for name in HELD_OUT_MAPS:
        r, angles, labels = sample_scans(from_floor(ipa_floor(name, data_dir=data_root())), count=scans, config=cfg,
                                         rng=rng)
        truth += labels
        maps += [name] * len(labels)
        front = np.abs(angles) <= math.pi / 2 + 1e-9
        extent = scan_fov_deg(float(angles[1] - angles[0]), angles.size)
        preds[WAYS[0]] += _predict(shipped, r, angles, cfg.range_max)
        preds[WAYS[1]] += _predict(shipped, r[:, front], angles[front], cfg.range_max)
        preds[WAYS[2]] += _predict(laser_model_for(extent), r, angles, cfg.range_max)
    return {"fov_deg": fov, "beams": cfg.beams, "model_fov_deg": nearest_fov(fov), "scans": len(truth),
            "ways": {w: score(truth, p, maps) for w, p in preds.items()}}


def report(rows: list[dict[str, Any]], args: argparse.Namespace) -> str:
    lines = ["# The laser scene classifier per field of view (simulated held-out ipa maps)", "",
             f"{args.scans} scans per held-out map ({', '.join(HELD_OUT_MAPS)}), pose seed {args.seed}; the laser "
             "of each row: one beam per degree, the simulator's range, noise and dropouts.", "",
             "| field of view | scans | way | accuracy % | room vs hallway % | room % | hallway % | open_area % "
             "| worst map |", "|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        for w, s in row["ways"].items():
            label = w if w != "nearest model" else f"nearest model ({row['model_fov_deg']:g}°)"
            rec = " | ".join("–" if s["recall"][c] is None else f"{100 * s['recall'][c]:.1f}" for c in CLASSES)
            lines.append(f"| {row['fov_deg']:g}° | {row['scans']} | {label} | {100 * s['accuracy']:.1f} "
                         f"| {100 * s['room_vs_hallway']:.1f} | {rec} | {s['worst_map']['map']} "
                         f"{100 * s['worst_map']['value']:.1f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fovs", default="180,270,360")
    ap.add_argument("--scans", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="laser_fov")
    args = ap.parse_args()
    rows = [run(float(f), scans=args.scans, seed=args.seed) for f in int_ranges(args.fovs)]
    write_results(RESULTS / f"{args.out}.json", {"rows": rows}, indent=1)
    text = report(rows, args)
    write_results(RESULTS / f"{args.out}.md", text)
    print(text)


if __name__ == "__main__":
    main()
