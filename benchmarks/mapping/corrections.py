"""Corrections a person would type, on simulated tours with an injected error (issue 20, "Done when").

For every tour (a generated floor × a seed, the simulator's default guided tour) two errors are injected halfway,
each in its own run, and corrected at the end of the tour (before ``finish``) the way a person looking at the drawn
map would (mapping.corrections):

- **wrong label**: at the first node past halfway whose true region is not a hallway (room R), the guide says
  "this is the <wrong>" (a label of another category). Correction: a ``rename`` of the ML region holding that node
  to R's true label ("no, this is the office").
- **wrong merge**: halfway, two consecutive regions of the ML particle that lie in different true regions (the
  later one's nodes all after the earlier one's) are merged in every particle (the error a wrong merge of the filter
  makes). Correction: a ``split`` of the ML region holding the later one's first node, at that node ("this region is
  two rooms").

Reported per tour and run (clean = no error, error, corrected): for the wrong label the semantic accuracy (cosine of
the category distribution with the true category, §V-D) and P(true label) of R's nodes, and the semantic accuracy
of the other true regions; for the wrong merge the Jaccard index of the two true regions and the mean Jaccard of the
other true regions.

    python -m benchmarks.mapping.corrections                      # gen:0-1 x seed 0, 5 particles
    python -m benchmarks.mapping.corrections --floors 0 --seeds 0 --particles 3 --out /tmp/x

Writes benchmarks/results/corrections.{json,md}.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.cli import int_ranges
from benchmarks.provenance import write_results
from mapping.config import ParticleConfig, SemmapConfig, SimulationConfig
from mapping.evaluation.node_truth import node_truth
from mapping.evaluation.segmentation_metrics import best_jaccard
from mapping.evaluation.semantic_metrics import semantic_accuracy
from mapping.events import AnyEvent, CorrectionEvent, UtteranceEvent
from mapping.io.truth import Truth
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper
from mapping.simulation.generated_floor import generated_floor
from mapping.simulation.simulator import simulate_tour

ROOT = Path(__file__).resolve().parents[2]
DIGEST = "sha256:" + "0" * 64
Hook = Callable[[SemanticGraphMapper], list[AnyEvent]]


def _map(events: list[AnyEvent], cfg: SemmapConfig, *, at_node: int, inject: Hook | None, correct: Hook | None,
         mutate: Callable[[SemanticGraphMapper], None] | None = None) -> SemanticGraphMapper:
    """The tour with ``inject`` (or ``mutate``) applied once the map has ``at_node + 1`` nodes and ``correct`` at the end."""
    m = SemanticGraphMapper(cfg)
    done = False
    for e in events:
        m.push(e)
        if not done and len(m.nodes) > at_node:
            done = True
            for extra in inject(m) if inject else []:
                m.push(extra)
            if mutate is not None:
                mutate(m)
    for extra in correct(m) if correct else []:
        m.push(extra)
    m.finish()
    return m


def _scores(m: SemanticGraphMapper, truth: Truth) -> dict[str, Any]:
    doc = semantic_map(m, input_digest=DIGEST)
    nt = node_truth(doc, truth)
    regions = {r.id: r for r in doc.regions}
    dists = [regions[int(r)].category for r in nt.map_regions]
    labels = [regions[int(r)].labels for r in nt.map_regions]
    true_labels = [str(getattr(truth.at(doc.nodes[int(i)].t), "label", "")) for i in np.argsort(
        [n.t for n in doc.nodes], kind="stable")]
    return {"acc": semantic_accuracy(nt.true_regions, nt.true_categories, dists),
            "jaccard": best_jaccard(nt.true_regions, [int(r) for r in nt.map_regions]),
            "p_label": _mean_by(nt.true_regions, [lab.get(w, 0.0) for lab, w in zip(labels, true_labels)]),
            "node_region": {int(n): g for n, g in zip(nt.node_ids, nt.true_regions)}}


def _mean_by(groups: list[str], values: list[float]) -> dict[str, float]:
    out: dict[str, list[float]] = {}
    for g, v in zip(groups, values):
        out.setdefault(g, []).append(v)
    return {g: float(np.mean(v)) for g, v in out.items()}


def _others(scores: dict[str, float], skip: set[str]) -> float:
    vals = [v for g, v in scores.items() if g not in skip]
    return float(np.mean(vals)) if vals else float("nan")


def run_one(job: tuple[int, int, int]) -> dict[str, Any]:
    floor, seed, particles = job
    tour = simulate_tour(generated_floor(seed=floor), config=SimulationConfig(), rng=np.random.default_rng(seed))
    truth = Truth(tour.truth)
    cfg = SemmapConfig(particles=ParticleConfig(count=particles, seed=seed))
    events = list(tour.events)
    t0 = time.perf_counter()
    clean_m = _map(events, cfg, at_node=10**9, inject=None, correct=None)
    clean = _scores(clean_m, truth)
    n = len(clean_m.nodes)
    row: dict[str, Any] = {"floor": f"gen:{floor}", "seed": seed, "particles": particles, "nodes": n}

    # -- wrong label ------------------------------------------------------------------------
    room_node = next((k for k in range(n // 2, n) if truth.at(clean_m.nodes[k].t).category != "hallway"), None)
    if room_node is not None:
        rec = truth.at(clean_m.nodes[room_node].t)
        true_label, room = str(getattr(rec, "label", "")), rec.region
        wrong = "kitchen" if rec.category != "kitchen" else "office"

        def say_wrong(m: SemanticGraphMapper) -> list[AnyEvent]:
            return [UtteranceEvent(t=float(m.nodes[-1].t), text=f"this is the {wrong}")]

        def rename(m: SemanticGraphMapper) -> list[AnyEvent]:
            topo = m.ml_particle().topology
            r = topo.region_of[room_node]
            return [CorrectionEvent(t=float(m.nodes[-1].t), kind="rename", nodes=[list(topo.members[r])],
                                    label=true_label, regions=[r])]

        err = _scores(_map(events, cfg, at_node=room_node, inject=say_wrong, correct=None), truth)
        fix = _scores(_map(events, cfg, at_node=room_node, inject=say_wrong, correct=rename), truth)
        row["label"] = {
            "room": room, "category": rec.category, "true_label": true_label, "wrong_label": wrong,
            "acc_room": [s["acc"][room] for s in (clean, err, fix)],
            "p_true_label_room": [s["p_label"][room] for s in (clean, err, fix)],
            "acc_others": [_others(s["acc"], {room}) for s in (clean, err, fix)],
        }  # fmt: skip

    # -- wrong merge ------------------------------------------------------------------------
    half = n // 2
    state: dict[str, Any] = {}

    def merge_wrongly(m: SemanticGraphMapper) -> None:
        topo = m.ml_particle().topology
        spans = sorted((min(v), max(v), r) for r, v in topo.members.items() if v)
        for (a0, a1, _a), (b0, _b1, _b) in zip(spans, spans[1:]):
            ga, gb = clean["node_region"].get(a0), clean["node_region"].get(b0)
            if a1 < b0 and ga is not None and gb is not None and ga != gb:
                state.update(first=a0, second=b0, rooms=sorted({ga, gb}))
                for p in m.particles:
                    keep, absorb = p.topology.region_of[a0], p.topology.region_of[b0]
                    if keep != absorb:
                        p.topology.merge(keep, absorb)
                        p.semantics.merge(keep, absorb)
                return

    def split(m: SemanticGraphMapper) -> list[AnyEvent]:
        if not state:
            return []
        topo = m.ml_particle().topology
        k = state["second"]
        members = topo.members[topo.region_of[k]]
        before, after = [x for x in members if x < k], [x for x in members if x >= k]
        state["split"] = bool(before)
        if not before:  # the filter split them again by itself
            return []
        return [CorrectionEvent(t=float(m.nodes[-1].t), kind="split", nodes=[before, after], at_node=k,
                                regions=[topo.region_of[k]])]

    err_m = _map(events, cfg, at_node=half, inject=None, correct=None, mutate=merge_wrongly)
    if state:
        rooms = set(state["rooms"])
        err = _scores(err_m, truth)
        fix = _scores(_map(events, cfg, at_node=half, inject=None, correct=split, mutate=merge_wrongly), truth)
        row["merge"] = {
            "rooms": state["rooms"], "at_node": state["second"], "corrected": state.get("split", False),
            "jaccard_rooms": [float(np.mean([s["jaccard"][g] for g in rooms])) for s in (clean, err, fix)],
            "jaccard_others": [_others(s["jaccard"], rooms) for s in (clean, err, fix)],
            "acc_rooms": [float(np.mean([s["acc"][g] for g in rooms])) for s in (clean, err, fix)],
        }  # fmt: skip
    row["seconds"] = round(time.perf_counter() - t0, 1)
    return row


def _f(v: float) -> str:
    return f"{v:.3f}"


def markdown(rows: list[dict[str, Any]], args: argparse.Namespace) -> str:
    lines = [
        "# Corrections on simulated tours with an injected error",
        "",
        f"Generated floors {args.floors} × seeds {args.seeds}, {args.particles} particles, the simulator's default "
        "tour. Each cell: clean → with the error → corrected (benchmarks/mapping/corrections.py explains the "
        "errors and the corrections).",
        "",
        "## Wrong label (\"this is the <wrong>\" in room R; corrected by a rename of R's ML region)",
        "",
        "| floor | seed | nodes | R (category) | said / true label | accuracy of R | P(true label) in R "
        "| accuracy of the other regions |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lab = r.get("label")
        if lab:
            lines.append(
                f"| {r['floor']} | {r['seed']} | {r['nodes']} | {lab['room']} ({lab['category']}) | {lab['wrong_label']} / "
                f"{lab['true_label']} | {' → '.join(map(_f, lab['acc_room']))} | "
                f"{' → '.join(map(_f, lab['p_true_label_room']))} | {' → '.join(map(_f, lab['acc_others']))} |")
    lines += [
        "",
        "## Wrong merge (two consecutive ML regions in different true rooms merged halfway; corrected by a split)",
        "",
        "| floor | seed | rooms | split at node | corrected | Jaccard of the two rooms | Jaccard of the others "
        "| accuracy of the two rooms |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        mg = r.get("merge")
        if mg:
            lines.append(
                f"| {r['floor']} | {r['seed']} | {', '.join(mg['rooms'])} | {mg['at_node']} | {mg['corrected']} | "
                f"{' → '.join(map(_f, mg['jaccard_rooms']))} | {' → '.join(map(_f, mg['jaccard_others']))} | "
                f"{' → '.join(map(_f, mg['acc_rooms']))} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--floors", default="0-1", help="generated floor seeds, e.g. 0-4 or 0,2")
    ap.add_argument("--seeds", default="0", help="tour and filter seeds")
    ap.add_argument("--particles", type=int, default=5)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "corrections")
    args = ap.parse_args()
    rows = [run_one((f, s, args.particles)) for f in int_ranges(args.floors) for s in int_ranges(args.seeds)]
    payload = {"floors": args.floors, "seeds": args.seeds, "particles": args.particles, "tours": rows}
    write_results(args.out.with_suffix(".json"), payload)
    write_results(args.out.with_suffix(".md"), markdown(rows, args))
    print(markdown(rows, args))


if __name__ == "__main__":
    main()
