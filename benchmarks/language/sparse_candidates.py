"""Candidate regions under sparse narration (issue 19 items 3-4): the rooms a sparse narrator names but the robot
never entered, and what ``language.candidate_regions`` does with them.

    OMP_NUM_THREADS=1 python -m benchmarks.language.sparse_candidates [--tours lab_b_scan/0,office_b/1]
        [--narrator third] [--set section.field=value] [--workers 1] [--out PATH]

Every tour is the varied test bed's (``benchmarks.mapping.varied_tours``, variant ``baseline``, 10 particles,
particle seed = tour seed; the tours of ``benchmarks.language.sparse_diagnostics``), mapped without language and
with the narrator's utterances and ``candidate_regions`` on. On the final ML particle of the run with language:

* per utterance whose referent room holds no node of the map (``unentered``): the nodes whose scan, at their true
  pose, has at least ``SEEN_BEAMS`` beam ends in that room (``seen_by``: how many, the first one, and the node the
  utterance was said at); whether a candidate region of the map lies in it (its lattice points' majority room,
  through a local rigid fit of the estimated node positions onto the true ones, the map frame drifting from the
  truth frame); the clause mass (Σ P(Φ = 1)) on that candidate, on other candidates and on mapped regions; and the
  candidate's most likely category and P(true category), with the clause and at the prior (no factor);
* per tour: the language gain (``narrators.tour_gain``, the node-based metric of the paper, unchanged) and the
  **seen-room accuracy**, the score of a candidate's label: over the true rooms with no node but a candidate, the
  cosine (§V-D) of the candidate's category belief with the room's category, with language against the prior
  (without language a candidate has no factor: its belief is the prior), for every such room and for the rooms the
  narrator named.

Nothing is fitted here. Writes ``benchmarks/results/sparse_candidates.{json,md}`` (``--out`` elsewhere).
"""

from __future__ import annotations

import argparse
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.cli import config_overrides
from benchmarks.language.candidate_regions import to_truth
from benchmarks.language.narrators import NARRATORS, narrate_variant, tour_gain
from benchmarks.language.sparse_diagnostics import DEFAULT_TOURS
from benchmarks.mapping.varied_tours import DIGEST, narrated_events, variant_tour
from benchmarks.provenance import RESULTS, write_results
from mapping.candidate_regions import CandidateBelief, candidate_beliefs
from mapping.config import LanguageConfig, ParticleConfig, SemmapConfig
from mapping.evaluation.map_metrics import evaluate_map
from mapping.evaluation.semantic_metrics import cosine_to_one_hot
from mapping.geometry import compose
from mapping.io.truth import Truth
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper

#: A node "saw" a room when at least this many of its beams end in it (at the node's true pose).
SEEN_BEAMS = 10


def _mapper(events: list, seed: int, language: bool, overrides: dict[str, Any]) -> SemanticGraphMapper:  # type: ignore[type-arg]
    cfg = SemmapConfig(particles=ParticleConfig(count=10, seed=seed), language=LanguageConfig(enabled=language))
    return SemanticGraphMapper(cfg.with_overrides(overrides)).run(events)


def candidate_tour(job: tuple[str, int, str, dict[str, Any]]) -> dict[str, Any]:
    """Map one tour without language and with ``narrator`` and candidate regions, and follow every unentered
    referent to the candidates."""
    building, seed, narrator, overrides = job
    tour = variant_tour("baseline", building, seed)
    truth = Truth(tour.truth)
    floor = tour.floor
    with_cand = {**overrides, "language.candidate_regions": True}
    m0 = _mapper(tour.events, seed, False, overrides)
    m1 = _mapper(narrated_events(tour, building, seed, narrator), seed, True, with_cand)
    e0 = evaluate_map(semantic_map(m0, input_digest=DIGEST), truth)
    e1 = evaluate_map(semantic_map(m1, input_digest=DIGEST), truth)
    rng = np.random.default_rng([seed, sum(map(ord, building)), sum(map(ord, narrator))])
    lines = narrate_variant(tour, NARRATORS[narrator], rng)

    ml = m1.ml_particle()
    nodes = m1.nodes
    est = ml.est[: len(nodes), :2]
    true_pose = np.array([[truth.at(n.t).x, truth.at(n.t).y, truth.at(n.t).theta] for n in nodes])
    entered = {truth.at(n.t).region for n in nodes}
    room_id = [r.id for r in floor.rooms]
    category_of = {r.id: r.category for r in floor.rooms}

    def room_of_points(xy: np.ndarray) -> str | None:
        world = np.array([compose(tour.start_pose, [*to_truth(est, true_pose[:, :2], tuple(p)), 0.0])[:2] for p in xy])
        k = [int(i) for i in floor.region_at(world) if i >= 0]
        return room_id[Counter(k).most_common(1)[0][0]] if k else None

    beliefs = candidate_beliefs(ml, m1.narration) if m1.narration is not None else []
    cand_room = [room_of_points(b.region.points) for b in beliefs]
    sem = ml.semantics
    prior = sem.unvisited_distributions(())[0]
    cats = tuple(sem.categories)

    def dist(p: np.ndarray) -> dict[str, float]:
        return {c: float(v) for c, v in zip(cats, p)}

    # Beam ends per node and room at the true poses (what each node saw).
    seen: dict[str, list[int]] = {}
    for i, n in enumerate(nodes):
        pts = n.scan.points()
        world = compose(tour.start_pose, true_pose[i])
        c, s = np.cos(world[2]), np.sin(world[2])
        xy = pts @ np.array([[c, s], [-s, c]]) + world[:2]
        for k, cnt in Counter(int(v) for v in floor.region_at(xy) if v >= 0).items():
            if cnt >= SEEN_BEAMS:
                seen.setdefault(room_id[k], []).append(n.id)

    def belief_of(xy: tuple[float, float]) -> int | None:
        hits = [i for i, b in enumerate(beliefs) if b.region.contains(np.asarray(xy), margin=0.2)]
        return min(hits, key=lambda i: float(np.hypot(*(np.asarray(beliefs[i].region.centroid) - xy)))) if hits else None

    utterances = []
    lost = 0.0  # clause mass on candidates from utterances whose referent the map has (a wrong place for it)
    for k, (t, text, rec) in enumerate(lines):
        ref = rec["referent"]
        h = m1.narration.heard.get(f"utterance:{k}") if m1.narration is not None else None
        if ref in entered:
            lost += sum(rho for g in (h.groundings.get(ml.id, []) if h is not None else []) for _, rho in g.candidates)
            continue
        on_ref = on_other = on_mapped = 0.0
        for g in h.groundings.get(ml.id, []) if h is not None else []:
            on_mapped += sum(g.regions.values())
            for c, rho in g.candidates:
                i = belief_of(c.centroid)
                if i is not None and cand_room[i] == ref:
                    on_ref += rho
                else:
                    on_other += rho
        mine = [i for i, r in enumerate(cand_room) if r == ref]
        b: CandidateBelief | None = beliefs[mine[0]] if mine else None
        cat = category_of.get(ref)
        utterances.append({
            "text": text, "kind": rec["kind"], "relation": rec["relation"], "referent": ref, "category": cat,
            "said_at_node": h.node if h is not None else None, "seen_by": len(seen.get(ref, [])),
            "first_seen_by": min(seen[ref]) if ref in seen else None, "candidate": b is not None,
            "candidate_area": round(b.region.area, 1) if b else None,
            "mass_referent_candidate": round(on_ref, 3), "mass_other_candidates": round(on_other, 3),
            "mass_mapped": round(on_mapped, 3),
            "top_with": cats[int(np.argmax(b.category))] if b else None, "top_prior": cats[int(np.argmax(prior))],
            "p_true_with": round(float(b.category[cats.index(cat)]), 3) if b and cat in cats else None,
            "p_true_prior": round(float(prior[cats.index(cat)]), 3) if cat in cats else None,
        })
    named = {u["referent"] for u in utterances}
    rooms = []
    for b, r in zip(beliefs, cand_room):
        if r is None or r in entered:
            continue
        rooms.append({"room": r, "category": category_of[r], "named": r in named, "area": round(b.region.area, 1),
                      "cos_with": round(cosine_to_one_hot(dist(b.category), category_of[r]), 3),
                      "cos_prior": round(cosine_to_one_hot(dist(prior), category_of[r]), 3)})
    c0 = {c.category: c.semantic_accuracy for c in e0.by_category}
    c1 = {c.category: c.semantic_accuracy for c in e1.by_category}
    return {"building": building, "seed": seed, "narrator": narrator, "overrides": with_cand,
            "gain": tour_gain(c1, c0), "semantic_without": e0.semantic_accuracy, "semantic_with": e1.semantic_accuracy,
            "candidates": len(beliefs), "candidates_unentered_rooms": len({r["room"] for r in rooms}),
            "utterances": len(lines), "mass_on_candidates_mapped_referents": round(lost, 3),
            "unentered": utterances, "candidate_rooms": rooms}


def _mean(xs: list[float]) -> float:
    return float(np.mean(xs)) if xs else float("nan")


def report(rows: list[dict[str, Any]]) -> str:
    lines = ["# Sparse narration: unentered referents and candidate regions", "",
             "| tour | gain (node metric) | utterances | unentered referents | seen by a node | with a candidate | "
             "candidate gets mass | candidate's top category right (with / prior) | seen-room cos with / prior (all; named) | "
             "mass on candidates from mapped referents |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    tot: Counter[str] = Counter()
    allrooms: list[dict[str, Any]] = []
    for r in rows:
        u = r["unentered"]
        rs = r["candidate_rooms"]
        nm = [x for x in rs if x["named"]]
        right_w = sum(x["top_with"] == x["category"] for x in u if x["candidate"])
        right_p = sum(x["top_prior"] == x["category"] for x in u if x["candidate"])
        lines.append(
            f"| {r['building']}/{r['seed']} | {r['gain']:+.1f} | {r['utterances']} | {len(u)} | "
            f"{sum(x['seen_by'] > 0 for x in u)} | {sum(x['candidate'] for x in u)} | "
            f"{sum(x['mass_referent_candidate'] > 0 for x in u)} | {right_w} / {right_p} | "
            f"{_mean([x['cos_with'] for x in rs]):.3f} / {_mean([x['cos_prior'] for x in rs]):.3f} ({len(rs)} rooms); "
            f"{_mean([x['cos_with'] for x in nm]):.3f} / {_mean([x['cos_prior'] for x in nm]):.3f} ({len(nm)}) | "
            f"{r['mass_on_candidates_mapped_referents']:.2f} |")
        tot["utterances"] += r["utterances"]
        tot["unentered"] += len(u)
        tot["seen"] += sum(x["seen_by"] > 0 for x in u)
        tot["candidate"] += sum(x["candidate"] for x in u)
        tot["mass"] += sum(x["mass_referent_candidate"] > 0 for x in u)
        tot["right_with"] += right_w
        tot["right_prior"] += right_p
        allrooms += rs
    nm = [x for x in allrooms if x["named"]]
    lines += ["", f"Totals: {tot['utterances']} utterances, {tot['unentered']} about a room with no node; "
              f"{tot['seen']} of those rooms seen by a node's scan (≥ {SEEN_BEAMS} beam ends at the true pose), "
              f"{tot['candidate']} with a candidate region in the ML map, {tot['mass']} of whose clauses put mass on it; "
              f"the candidate's most likely category is right for {tot['right_with']} with language, "
              f"{tot['right_prior']} at the prior. Mean gain {_mean([r['gain'] for r in rows]):+.2f} pts. Seen-room "
              f"accuracy (cosine, candidates in unentered rooms): {_mean([x['cos_with'] for x in allrooms]):.3f} with "
              f"language against {_mean([x['cos_prior'] for x in allrooms]):.3f} at the prior over {len(allrooms)} "
              f"rooms; named rooms {_mean([x['cos_with'] for x in nm]):.3f} against "
              f"{_mean([x['cos_prior'] for x in nm]):.3f} ({len(nm)}).", "",
              "## Unentered referents", "",
              "| tour | utterance | referent (category) | said at node | seen by nodes (first) | candidate (m²) | "
              "mass: referent cand. / other cand. / mapped | top category with / prior | P(true) with / prior |",
              "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        for x in r["unentered"]:
            lines.append(
                f"| {r['building']}/{r['seed']} | {x['text']} | {x['referent']} ({x['category']}) | {x['said_at_node']} | "
                f"{x['seen_by']} ({x['first_seen_by']}) | {x['candidate_area'] if x['candidate'] else 'none'} | "
                f"{x['mass_referent_candidate']:.2f} / {x['mass_other_candidates']:.2f} / {x['mass_mapped']:.2f} | "
                f"{x['top_with']} / {x['top_prior']} | {x['p_true_with']} / {x['p_true_prior']} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tours", default=",".join(DEFAULT_TOURS), help="building/seed,...")
    ap.add_argument("--narrator", default="third", choices=sorted(NARRATORS))
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=RESULTS / "sparse_candidates")
    args = ap.parse_args()
    overrides = config_overrides(args.set)
    jobs = [(t.split("/")[0], int(t.split("/")[1]), args.narrator, overrides) for t in args.tours.split(",")]
    rows = []
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for r in pool.map(candidate_tour, jobs):
            print(f"{r['building']}/{r['seed']}: gain {r['gain']:+.1f}, {len(r['unentered'])} unentered, "
                  f"{sum(x['candidate'] for x in r['unentered'])} with a candidate", flush=True)
            rows.append(r)
    write_results(args.out.with_suffix(".json"), {"narrator": args.narrator, "overrides": overrides, "tours": rows},
                  indent=1)
    text = report(rows)
    write_results(args.out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
