"""Rooms the robot enters briefly (issue 19 item 3): what becomes of them, and what they cost in Jaccard.

For every tour of a tour set, map it (10 particles, particle seed = tour seed; language off on ``varied`` as that
benchmark's runs without language, on for ``quality`` as ``benchmarks.mapping.quality`` maps; ``--language``
overrides) with the defaults or
``--set SECTION.FIELD=VALUE`` overrides, with the bisection and merge steps recorded along each particle's lineage
(``benchmarks.mapping.segmentation_diagnostics.LineageLog``, an observer: the map is unchanged). Every true room
with at most ``--max-nodes`` map nodes is a *brief room*; its fate along the maximum-likelihood particle's lineage
is ``segmentation_diagnostics.classify``'s cause (``has_own_region``, ``never_cut``, ``cut_rejected``,
``merged_back``, ``split_elsewhere``, ``diluted``), with its best eq. 6 proposal.

The map's segmentation Jaccard is the mean over true rooms of each room's best Jaccard, so a room's loss is
``1 − J_room``; the share of the tour's loss the brief rooms account for is the sum of their losses over the
sum of every room's.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.brief_rooms --tours varied --seeds 0-2 --out PATH
    ... --tours quality --seeds 0          # benchmarks.mapping.quality's 13 floors
    ... --set regions.excursion_alpha=1    # an option

Tour sets: ``varied`` is ``benchmarks.mapping.varied_tours --quick --variants baseline`` (lab_b_scan, office_b,
office_f); ``quality`` is ``benchmarks.mapping.quality``'s floors (5 generated + 8 ipa). Writes PATH.{json,md}.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.cli import config_overrides, int_ranges
from benchmarks.mapping.quality import IPA_FLOORS, make_tour
from benchmarks.mapping.segmentation_diagnostics import LineageLog, classify
from benchmarks.mapping.varied_tours import BUILDINGS, variant_tour
from benchmarks.provenance import RESULTS, write_results
from mapping.config import LanguageConfig, ParticleConfig, SemmapConfig
from mapping.evaluation.map_metrics import evaluate_map
from mapping.io.truth import Truth
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper

DIGEST = "sha256:" + "0" * 64
TOUR_SETS = {"varied": BUILDINGS[:3], "quality": [f"gen:{i}" for i in range(1, 6)] + IPA_FLOORS}


def _tour(tour_set: str, building: str, seed: int):  # type: ignore[no-untyped-def]
    return variant_tour("baseline", building, seed) if tour_set == "varied" else make_tour(building, seed)


def run_one(job: tuple[str, str, int, int, dict[str, object], int, bool]) -> dict[str, Any]:
    tour_set, building, seed, particles, overrides, max_nodes, language = job
    tour = _tour(tour_set, building, seed)
    truth = Truth(tour.truth)
    cfg = SemmapConfig(particles=ParticleConfig(count=particles, seed=seed),
                       language=LanguageConfig(enabled=language)).with_overrides(overrides)
    log = LineageLog()
    mapper = SemanticGraphMapper(cfg, observers=[log])
    log.mapper = mapper
    t0 = time.perf_counter()
    mapper.run(tour.events)
    secs = time.perf_counter() - t0
    m = evaluate_map(semantic_map(mapper, input_digest=DIGEST), truth)
    ml = mapper.ml_particle()
    recs = [truth.at(n.t) for n in mapper.nodes]
    node_true = [r.region for r in recs]
    node_cat = [r.category for r in recs]
    jac = {r.region: r.segmentation_accuracy for r in m.by_region}
    brief = []
    for room_id, k in sorted(Counter(node_true).items()):
        if k > max_nodes:
            continue
        room = {i for i, r in enumerate(node_true) if r == room_id}
        c = classify(room_id, room, node_true, node_cat, log.of(ml), mapper, ml)
        brief.append({"room": room_id, "category": c["category"], "nodes": k, "visits": c["visits"],
                      "cause": c["cause"], "jaccard": round(jac.get(room_id, 0.0), 3),
                      "isolating_by_outcome": c["isolating_by_outcome"],
                      "p_any_isolating_accepted": c["p_any_isolating_accepted"],
                      "best_proposal_ncut_room_vs_rest": c["best_proposal_ncut_room_vs_rest"],
                      "best_proposal_prob_room_vs_rest": c["best_proposal_prob_room_vs_rest"],
                      "ownership": c["ownership"]})
    loss_all = sum(1.0 - v for v in jac.values())
    loss_brief = sum(1.0 - b["jaccard"] for b in brief)
    return {
        "tour_set": tour_set, "building": building, "seed": seed, "nodes": m.nodes, "true_rooms": m.true_regions,
        "regions": m.map_regions, "jaccard": m.segmentation_accuracy,
        "S_c_ratio": m.topology.compactness / max(m.ceiling.compactness, 1e-9),
        "topological_error": m.topology.topological_error, "semantic_no_language": m.semantic_accuracy,
        "jaccard_loss_points": 100.0 * loss_all / max(len(jac), 1),
        "brief_loss_points": 100.0 * loss_brief / max(len(jac), 1),
        "brief_loss_share": loss_brief / loss_all if loss_all > 0 else 0.0,
        "brief_rooms": brief, "seconds": round(secs, 1),
    }


def _pct(x: float) -> str:
    return f"{100 * x:.1f}"


def report(rows: list[dict[str, Any]], *, title: str, max_nodes: int) -> str:
    lines = [f"# Briefly entered rooms (≤ {max_nodes} nodes): {title}", "",
             "| tour | seed | nodes | rooms | regions | Jaccard % | S_c / ceil | topo err % | semantic % (no lang) "
             "| brief rooms (own region) | Jaccard loss (pts) | of it brief rooms (pts, share) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        own = sum(b["cause"] == "has_own_region" for b in r["brief_rooms"])
        lines.append(
            f"| {r['building']} | {r['seed']} | {r['nodes']} | {r['true_rooms']} | {r['regions']} | {_pct(r['jaccard'])} "
            f"| {r['S_c_ratio']:.2f} | {_pct(r['topological_error'])} | {_pct(r['semantic_no_language'])} "
            f"| {len(r['brief_rooms'])} ({own}) | {r['jaccard_loss_points']:.1f} | {r['brief_loss_points']:.1f} "
            f"({100 * r['brief_loss_share']:.0f} %) |")
    lines += ["", "| mean | | | | | " + " | ".join([
        _pct(float(np.mean([r["jaccard"] for r in rows]))), f"{np.mean([r['S_c_ratio'] for r in rows]):.2f}",
        _pct(float(np.mean([r["topological_error"] for r in rows]))),
        _pct(float(np.mean([r["semantic_no_language"] for r in rows])))]) + " | | "
        f"{np.mean([r['jaccard_loss_points'] for r in rows]):.1f} | {np.mean([r['brief_loss_points'] for r in rows]):.1f} |"]
    by_n: dict[int, Counter[str]] = {}
    for r in rows:
        for b in r["brief_rooms"]:
            by_n.setdefault(b["nodes"], Counter())[b["cause"]] += 1
    causes = ["has_own_region", "never_cut", "cut_rejected", "merged_back", "split_elsewhere", "diluted"]
    lines += ["", "## Brief rooms by node count and fate (ML particle's lineage)", "",
              "| nodes | rooms | " + " | ".join(causes) + " |", "|---|---|" + "---|" * len(causes)]
    for n in sorted(by_n):
        lines.append(f"| {n} | {sum(by_n[n].values())} | " + " | ".join(str(by_n[n][c]) for c in causes) + " |")
    lines += ["", "## Every brief room", "",
              "| tour | seed | room | category | nodes | visits | fate | room Jaccard | isolating proposals "
              "| P(any accepted) | best room/rest Nc (P6) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        for b in r["brief_rooms"]:
            nc = b["best_proposal_ncut_room_vs_rest"]
            best = "–" if nc is None or not np.isfinite(nc) else f"{nc:.2f} ({b['best_proposal_prob_room_vs_rest']:.3f})"
            lines.append(
                f"| {r['building']} | {r['seed']} | {b['room']} | {b['category']} | {b['nodes']} | {b['visits']} "
                f"| {b['cause']} | {b['jaccard']:.2f} | {b['isolating_by_outcome'] or '–'} "
                f"| {b['p_any_isolating_accepted']:.2f} | {best} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tours", choices=sorted(TOUR_SETS), default="varied")
    ap.add_argument("--buildings", default=None)
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--max-nodes", type=int, default=5)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE")
    ap.add_argument("--language", choices=["on", "off"], default=None, help="default: off for varied, on for quality")
    ap.add_argument("--out", type=Path, default=RESULTS / "brief_rooms")
    args = ap.parse_args()
    overrides = config_overrides(args.set)
    buildings = args.buildings.split(",") if args.buildings else TOUR_SETS[args.tours]
    language = (args.language or ("on" if args.tours == "quality" else "off")) == "on"
    jobs = [(args.tours, b, s, args.particles, overrides, args.max_nodes, language) for s in int_ranges(args.seeds)
            for b in buildings]
    rows = []
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for row in pool.map(run_one, jobs):
            print(f"{row['building']:16s} seed {row['seed']} J {_pct(row['jaccard'])} topo "
                  f"{_pct(row['topological_error'])} brief {len(row['brief_rooms'])} ({row['seconds']} s)", flush=True)
            rows.append(row)
    title = (f"`{args.tours}` tours, seeds {args.seeds}, {args.particles} particles, language {'on' if language else 'off'}, "
             f"overrides {overrides or 'none'}")
    write_results(args.out.with_suffix(".json"), {"tour_set": args.tours, "overrides": overrides, "language": language, "tours": rows},
                  indent=1)
    text = report(rows, title=title, max_nodes=args.max_nodes)
    write_results(args.out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
