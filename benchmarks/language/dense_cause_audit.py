"""Issue 19: the dense-narration accuracy the varied bed loses, by the five causes of the issue (a)-(e).

    OMP_NUM_THREADS=1 python -m benchmarks.language.dense_cause_audit [--buildings A,B] [--seeds 0-2]
        [--narrator dense] [--set SECTION.FIELD=VALUE ...] [--from DIAG.json ...] --out PATH

The metric (``mapping.evaluation.semantic_metrics``, ICRA 2014 §V-D) counts **ground-truth rooms**: a node of room G
scores cos(P(C | its map region), e_c), averaged per room, then over the tour's rooms. So a room loses
(1 − its accuracy) / rooms of the tour's accuracy. Every tour is mapped exactly as
``benchmarks.language.dense_diagnostics`` maps it (the varied bed's baseline tour, the dense narrator or
``--narrator``'s, e.g. ``dense_every_room``, nothing patched:
the ML particle's semantic layer and label factors are read after the run), and each node's cost there goes to one
of the diagnostic's causes; this audit folds those causes into the issue's five:

* **(a) segmentation**: ``mixed_region`` (the node's region is mostly another room of another category), and the
  ``soft`` / ``hallway`` / ``outvoted_by_labels`` losses caused by another category's labels that sit on nodes of
  their own room in the same region (the grounding was right; the region spans both rooms). Split by whether the
  lost room was heard (``a_heard``: its own label on the shared region, or the room named) or not (``a_unheard``).
* **(b) no utterance reached the room, appearance got it wrong**: ``never_named``, ``abstained``; ``soft`` and
  ``hallway`` losses on a region that holds no label factor.
* **(c) an utterance grounded to the wrong region**: ``mass_elsewhere`` (the room was named, its label landed on other
  regions), and the ``soft`` / ``hallway`` / ``outvoted_by_labels`` losses caused by labels about another room that
  sit on nodes of a room they are not about.
* **(d) the right label on the right region, outvoted by appearance or a correlation term**:
  ``outvoted_by_appearance``; ``soft`` losses on a region that holds the room's own category only.
* **(e) vocabulary / label-to-category mapping**: ``misworded`` (the room's utterances left factors, none of a word
  of its category).

A label's category is that of the room its utterance is about (the narrator's truth record; the diagnostic finds no
misworded room). The report also gives, for the rooms that lose most, their regions, labels and beliefs, and the
perfect-segmentation bracket of the same run (the ML particle's evidence with one region per true room).

``--from`` re-reads the per-tour rows of ``dense_diagnostics`` result files (nothing mapped).
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.cli import int_ranges, overrides_needing_out
from benchmarks.language.dense_diagnostics import diagnose_tour
from benchmarks.language.narrators import NARRATORS
from benchmarks.mapping.varied_tours import BUILDINGS
from benchmarks.provenance import read_results, write_results

#: The issue's five causes; (a) in two parts (the module docstring).
CLASSES = ("a_heard", "a_unheard", "b", "c", "d", "e")
TITLES = {"a_heard": "(a) segmentation, own label on the shared region", "a_unheard": "(a) segmentation, unheard",
          "b": "(b) no utterance reached it", "c": "(c) grounded to the wrong region",
          "d": "(d) outvoted by appearance / correlation", "e": "(e) vocabulary"}
_DIRECT = {"mixed_region": None, "never_named": "b", "abstained": "b", "mass_elsewhere": "c",
           "outvoted_by_labels": "c", "outvoted_by_appearance": "d", "misworded": "e"}


def foreign_labels(row: Mapping[str, Any]) -> dict[int, dict[str, dict[str, float]]]:
    """Map region → category → {"own_node": Σ ρ, "other_node": Σ ρ} of the label factors of every utterance about a
    room, by the category of the room the utterance is about; ``own_node`` when the factor sits on a node of that
    room (the grounding was right, the region also holds other rooms), ``other_node`` when it sits on a node of
    another room (grounded to the wrong place)."""
    out: dict[int, dict[str, dict[str, float]]] = defaultdict(lambda: defaultdict(lambda: defaultdict(float)))
    for room in row["rooms_detail"]:
        for u in room["utterances"]:
            for f in u["factors"]:
                if f["region"] is None:
                    continue
                where = "own_node" if f["room"] == room["room"] else "other_node"
                out[int(f["region"])][room["category"]][where] += float(f["rho"])
    return out


def classify_room(room: Mapping[str, Any], labels: Mapping[int, Mapping[str, Mapping[str, float]]]) -> dict[str, float]:
    """One room's loss (share of the tour's accuracy) by :data:`CLASSES`, from a ``dense_diagnostics`` room row and
    :func:`foreign_labels` of its tour. The diagnostic's per-cause loss is moved class by class (module docstring);
    ``soft``, ``hallway`` and ``outvoted_by_labels`` go by the labels on the room's regions, weighted by the room's
    nodes in each: another category's labels on the nodes of their own room (the region spans both rooms) are (a),
    on nodes of other rooms (c); the room's own category only, (d) (``soft``); no label, (b)."""
    c = room["category"]
    out = dict.fromkeys(CLASSES, 0.0)
    w = dict.fromkeys(("none", "own", "seg", "ground"), 0.0)  # the room's nodes by the labels on their region
    heard_shared = shared = 0
    for r in room["regions"]:
        mine = labels.get(int(r["region"]), {})
        seg = sum(v["own_node"] for k, v in mine.items() if k != c)
        ground = sum(v["other_node"] for k, v in mine.items() if k != c)
        own = sum(mine.get(c, {}).values())
        n = r["nodes"]
        if seg + ground > 0:
            w["seg"] += n * seg / (seg + ground)
            w["ground"] += n * ground / (seg + ground)
        elif own > 0:
            w["own"] += n
        else:
            w["none"] += n
        if r["majority_room"] != room["room"]:
            shared += n
            heard_shared += n if own > 0 else 0
    total = max(sum(w.values()), 1e-9)
    for cause, v in room["loss"].items():
        if cause == "mixed_region":
            f = heard_shared / max(shared, 1)
            out["a_heard"] += v * f
            out["a_unheard"] += v * (1.0 - f)
        elif cause in _DIRECT:
            out[_DIRECT[cause]] += v  # type: ignore[index]
        else:  # soft, hallway, outvoted_by_labels: by the labels on the room's regions
            seg = w["seg"] / total
            ground = w["ground"] / total
            rest = 1.0 - seg - ground
            out["a_heard" if room["named"] else "a_unheard"] += v * seg
            out["c"] += v * ground
            if cause == "soft" and w["own"] > 0:
                out["d"] += v * rest * w["own"] / max(w["own"] + w["none"], 1e-9)
                out["b"] += v * rest * w["none"] / max(w["own"] + w["none"], 1e-9)
            elif cause == "outvoted_by_labels":
                out["c"] += v * rest
            else:
                out["b"] += v * rest
    return {k: max(v, 0.0) for k, v in out.items()}  # the shares of one loss, so ≥ 0 (rounding aside)


def audit_row(row: Mapping[str, Any]) -> dict[str, Any]:
    """One tour: its loss by class, and every room's (rooms with a loss ≥ 1 point first)."""
    per_room = []
    total = dict.fromkeys(CLASSES, 0.0)
    labels = foreign_labels(row)
    for room in row["rooms_detail"]:
        cls = classify_room(room, labels)
        for k, v in cls.items():
            total[k] += v
        lost = (1.0 - room["accuracy"]) / row["rooms"]
        per_room.append({"room": room["room"], "category": room["category"], "nodes": room["nodes"],
                         "accuracy": room["accuracy"], "lost": lost, "classes": cls,
                         "main_class": max(cls, key=lambda k: cls[k]) if lost > 1e-9 else None,
                         "regions": [{"region": r["region"], "nodes": r["nodes"], "of": r["of"],
                                      "majority_room": r["majority_room"], "belief": r["belief"],
                                      "labels": r["labels"]} for r in room["regions"]]})
    per_room.sort(key=lambda r: -r["lost"])
    return {"building": row["building"], "seed": row["seed"], "semantic_accuracy": row["semantic_accuracy"],
            "rooms": row["rooms"], "perfect_segmentation": row.get("brackets", {}).get("perfect_segmentation"),
            "loss": total, "rooms_detail": per_room}


def report(tours: list[dict[str, Any]]) -> str:
    head = " | ".join(TITLES[k] for k in CLASSES)
    lines = ["# Dense narration: the loss by the issue's causes (a)-(e) (points of the tour's accuracy)", "",
             "The metric counts true rooms (per-node cosine, mean per room, mean over rooms). Rooms lost: rooms "
             "whose accuracy is below 0.5, by the class that takes most of their loss.", "",
             f"| building | seed | sem. % | lost (pts) | {head} | perfect seg. % | rooms lost (a/b/c/d/e) |",
             "|" + "---|" * (7 + len(CLASSES))]
    for t in tours:
        lost = [r for r in t["rooms_detail"] if r["accuracy"] < 0.5]
        by = defaultdict(int)
        for r in lost:
            by[(r["main_class"] or "-")[0]] += 1
        ps = t["perfect_segmentation"]
        lines.append(f"| {t['building']} | {t['seed']} | {100 * t['semantic_accuracy']:.1f} | "
                     f"{100 * sum(t['loss'].values()):.1f} | " + " | ".join(f"{100 * t['loss'][k]:.1f}" for k in CLASSES)
                     + f" | {'–' if ps is None else f'{100 * ps:.1f}'} | "
                     + "/".join(str(by[x]) for x in "abcde") + " |")
    mean = {k: float(np.mean([t["loss"][k] for t in tours])) for k in CLASSES}
    lost_all = sum(mean.values())
    pss = [t["perfect_segmentation"] for t in tours if t["perfect_segmentation"] is not None]
    lines.append(f"| **mean of {len(tours)}** | | {100 * np.mean([t['semantic_accuracy'] for t in tours]):.1f} | "
                 f"{100 * lost_all:.1f} | " + " | ".join(f"**{100 * mean[k]:.1f}** ({100 * mean[k] / max(lost_all, 1e-9):.0f} %)"
                                                        for k in CLASSES)
                 + (f" | {100 * np.mean(pss):.1f} | |" if pss else " | – | |"))
    for seed in sorted({t["seed"] for t in tours}):
        mine = [t for t in tours if t["seed"] == seed]
        lines.append(f"| mean seed {seed} | | {100 * np.mean([t['semantic_accuracy'] for t in mine]):.1f} | "
                     f"{100 * np.mean([sum(t['loss'].values()) for t in mine]):.1f} | "
                     + " | ".join(f"{100 * np.mean([t['loss'][k] for t in mine]):.1f}" for k in CLASSES) + " | | |")
    lines += ["", "Per building (mean over its seeds):", "", f"| building | sem. % | {head} |",
              "|" + "---|" * (2 + len(CLASSES))]
    for b in dict.fromkeys(t["building"] for t in tours):
        mine = [t for t in tours if t["building"] == b]
        lines.append(f"| {b} | {100 * np.mean([t['semantic_accuracy'] for t in mine]):.1f} | "
                     + " | ".join(f"{100 * np.mean([t['loss'][k] for t in mine]):.1f}" for k in CLASSES) + " |")
    lines += ["", "The rooms that lose ≥ 2 points of their tour (regions: id, the room's nodes / the region's, its "
              "majority room, top belief, labels heard on it):", "",
              "| tour | room | category | nodes | acc. | lost (pts) | class | regions |", "|---|---|---|---|---|---|---|---|"]
    for t in tours:
        for r in t["rooms_detail"]:
            if r["lost"] < 0.02:
                continue
            regs = "; ".join(
                f"R{g['region']} {g['nodes']}/{g['of']} ({g['majority_room']}) "
                + ",".join(f"{k} {v:.2f}" for k, v in list(g["belief"].items())[:2])
                + (" [" + ", ".join(f"{w} {rho:.2f}" for _, w, rho in g["labels"][:4]) + "]" if g["labels"] else "")
                for g in r["regions"][:3])
            lines.append(f"| {t['building']}/{t['seed']} | {r['room']} | {r['category']} | {r['nodes']} | "
                         f"{100 * r['accuracy']:.0f} | {100 * r['lost']:.1f} | {r['main_class']} | {regs} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--buildings", default=",".join(BUILDINGS))
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--narrator", default="dense", choices=sorted(NARRATORS))
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE")
    ap.add_argument("--from", dest="from_files", type=Path, nargs="*", default=[], metavar="JSON",
                    help="dense_diagnostics result files to re-read (nothing mapped)")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    overrides = overrides_needing_out(args.set, out_given=True)
    rows: list[dict[str, Any]] = []
    for f in args.from_files:
        src = read_results(f)
        rows += src["tours"]
        overrides = overrides or dict(src.get("overrides") or {})
    if not args.from_files:
        for b in args.buildings.split(","):
            for s in int_ranges(args.seeds):
                rows.append(diagnose_tour(b, s, narrator=args.narrator, particles=args.particles, overrides=overrides))
                print(f"{b}/{s}: sem {100 * rows[-1]['semantic_accuracy']:.1f} %", flush=True)
    tours = [audit_row(r) for r in rows]
    write_results(args.out.with_suffix(".json"), {"overrides": overrides, "sources": [str(f) for f in args.from_files],
                                                  "tours": tours}, sys.argv)
    text = report(tours)
    write_results(args.out.with_suffix(".md"), text, sys.argv)
    print(text)


if __name__ == "__main__":
    main()
