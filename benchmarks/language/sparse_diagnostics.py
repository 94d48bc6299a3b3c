"""Where sparse narration's label mass goes (issue 19 item 4): per utterance of the ``third`` narrator.

    OMP_NUM_THREADS=1 python -m benchmarks.language.sparse_diagnostics [--tours lab_b_scan/0,lab_f_scan/2]
        [--narrator third] [--set section.field=value] [--workers 2] [--out PATH]

Every tour is the varied test bed's (``benchmarks.mapping.varied_tours``, variant ``baseline``: the same simulated
tour, the same narrator's utterances, 10 particles, particle seed = tour seed), mapped without language and with
the narrator's utterances. Per utterance, in the final ML particle of the run with language:

* ``said_in``: the true room where the words were said; ``referent``: the room they name (narration truth);
* ``factors``: the label factors it holds (node, word, P(Φ = 1)) and, per factor, the final region of its node with
  that region's true rooms (node counts);
* ``changed``: over the nodes of the regions its factors sit on, how many changed their most likely category
  between the runs without and with language, and how many of those changed to the right / away from the right one;
  ``delta_cos``: the summed change of the nodes' §V-D cosine, split into the referent room's nodes and the others.

Per tour also every true room's semantic accuracy without / with and whether an utterance's factor sits on a region
holding any of its nodes (``named``), and the language gain (``benchmarks.language.narrators.tour_gain``) with its
per-category terms, and its ceiling: the gain if every utterance whose referent room has nodes in the map made
that room right (accuracy 1) and moved nothing else. Default tours: the quick buildings (lab_b_scan, office_b, office_f) × seeds 0-2 and the one
tour the ``third`` narrator made worse (lab_f_scan/2). Nothing is fitted here.
Writes ``benchmarks/results/sparse_diagnostics.{json,md}`` (``--out`` elsewhere).
"""

from __future__ import annotations

import argparse
import math
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.cli import config_overrides
from benchmarks.language.narrators import NARRATORS, narrate_variant, tour_gain
from benchmarks.mapping.varied_tours import DIGEST, narrated_events, variant_tour
from benchmarks.provenance import RESULTS, write_results
from mapping.config import LanguageConfig, ParticleConfig, SemmapConfig
from mapping.evaluation.map_metrics import MapMetrics, evaluate_map
from mapping.evaluation.semantic_metrics import cosine_to_one_hot
from mapping.io.truth import Truth
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantic_map import SemanticMap

DEFAULT_TOURS = [f"{b}/{s}" for b in ("lab_b_scan", "office_b", "office_f") for s in (0, 1, 2)] + ["lab_f_scan/2"]


def _node_view(doc: SemanticMap, truth: Truth) -> dict[int, dict[str, Any]]:
    """Node id → its map region, category distribution, most likely category and true room / category."""
    dist = {r.id: r.category for r in doc.regions}
    out = {}
    for n in doc.nodes:
        rec = truth.at(n.t)
        p = dist[n.region]
        out[n.id] = {"region": n.region, "dist": p, "top": max(p, key=lambda c: p[c]) if p else None,
                     "room": rec.region, "category": rec.category, "cos": cosine_to_one_hot(p, rec.category)}
    return out


def _by_category(m: MapMetrics) -> dict[str, float]:
    return {c.category: c.semantic_accuracy for c in m.by_category}


def ceiling_gain(rooms: list[dict[str, Any]], named: set[str]) -> float:
    """The tour's gain (points, ``tour_gain``'s mean over categories) if every room in ``named`` had accuracy 1 and
    every other room kept its accuracy without language (``rooms``: room, category, without)."""
    by_category: dict[str, list[float]] = defaultdict(list)
    for x in rooms:
        by_category[x["category"]].append((1.0 if x["room"] in named else x["without"]) - x["without"])
    return float(100.0 * np.mean([np.mean(v) for v in by_category.values()]))


def diagnose_tour(job: tuple[str, int, str, dict[str, Any]]) -> dict[str, Any]:
    """Map one tour without and with ``narrator``'s utterances (config ``overrides`` on both) and trace every
    utterance's label mass to the nodes it moved."""
    building, seed, narrator, overrides = job
    tour = variant_tour("baseline", building, seed)
    truth = Truth(tour.truth)

    def run(events: list, language: bool) -> SemanticGraphMapper:  # type: ignore[type-arg]
        cfg = SemmapConfig(particles=ParticleConfig(count=10, seed=seed), language=LanguageConfig(enabled=language))
        return SemanticGraphMapper(cfg.with_overrides(overrides) if overrides else cfg).run(events)

    m0 = run(tour.events, False)
    doc0 = semantic_map(m0, input_digest=DIGEST)
    events = narrated_events(tour, building, seed, narrator)
    rng = np.random.default_rng([seed, sum(map(ord, building)), sum(map(ord, narrator))])
    lines = narrate_variant(tour, NARRATORS[narrator], rng)
    m1 = run(events, True)
    doc1 = semantic_map(m1, input_digest=DIGEST)
    e0, e1 = evaluate_map(doc0, truth), evaluate_map(doc1, truth)
    v0, v1 = _node_view(doc0, truth), _node_view(doc1, truth)
    ml = m1.ml_particle()
    members: dict[int, list[int]] = defaultdict(list)
    for i, v in v1.items():
        members[v["region"]].append(i)
    utterances = []
    touched_rooms: set[str] = set()
    for k, (t, text, rec) in enumerate(lines):
        key = f"utterance:{k}"
        factors = ml.semantics.label_factors(key) if hasattr(ml.semantics, "label_factors") else ()
        regions = sorted({v1[n]["region"] for _, n, _, _ in factors if n in v1})
        nodes = [i for r in regions for i in members[r]]
        changed = [i for i in nodes if v0[i]["top"] != v1[i]["top"]]
        to_right = sum(v1[i]["top"] == v1[i]["category"] for i in changed)
        from_right = sum(v0[i]["top"] == v0[i]["category"] for i in changed)
        d_ref = math.fsum(v1[i]["cos"] - v0[i]["cos"] for i in nodes if v1[i]["room"] == rec["referent"])
        d_other = math.fsum(v1[i]["cos"] - v0[i]["cos"] for i in nodes if v1[i]["room"] != rec["referent"])
        for i in nodes:
            touched_rooms.add(v1[i]["room"])
        utterances.append({
            "key": key, "t": t, "text": text, "kind": rec["kind"], "relation": rec["relation"],
            "said_in": truth.at(t).region, "referent": rec["referent"],
            "referent_category": next((r.category for r in e1.by_region if r.region == rec["referent"]), None),
            "referent_nodes": sum(v["room"] == rec["referent"] for v in v1.values()),
            "factors": [{"node": n, "word": w, "rho": round(rho, 3), "place": bool(pl),
                         "region": v1[n]["region"] if n in v1 else None,
                         "region_rooms": dict(Counter(v1[i]["room"] for i in members[v1[n]["region"]]).most_common())
                         if n in v1 else {}} for pl, n, w, rho in factors],
            "nodes_under": len(nodes), "changed": len(changed), "changed_to_right": int(to_right),
            "changed_from_right": int(from_right),
            "delta_cos_referent": round(d_ref, 3), "delta_cos_other": round(d_other, 3),
        })
    s0 = {r.region: r.semantic_accuracy for r in e0.by_region}
    rooms = [{"room": r.region, "category": r.category, "nodes": r.nodes,
              "without": round(s0[r.region], 3), "with": round(r.semantic_accuracy, 3),
              "named": r.region in touched_rooms} for r in e1.by_region]
    c0, c1 = _by_category(e0), _by_category(e1)
    named = {u["referent"] for u in utterances if u["referent_nodes"] > 0}
    return {"building": building, "seed": seed, "narrator": narrator, "overrides": overrides,
            "gain": tour_gain(c1, c0),
            "ceiling_gain": ceiling_gain(rooms, named),
            "referents_mapped": len(named),
            "category_terms": {c: round(100 * (c1[c] - c0[c]), 2) for c in sorted(c1) if c in c0},
            "category_rooms": dict(Counter(r.category for r in e1.by_region)),
            "semantic_without": e0.semantic_accuracy, "semantic_with": e1.semantic_accuracy,
            "regions_without": e0.map_regions, "regions_with": e1.map_regions,
            "utterances": utterances, "rooms": rooms}


def report(rows: list[dict[str, Any]]) -> str:
    """Markdown: per tour the gain and its category terms, then one line per utterance."""
    lines = ["# Sparse narration: where each utterance's label mass goes", ""]
    tot = Counter()
    for r in rows:
        terms = ", ".join(f"{c} {v:+.1f} ({r['category_rooms'].get(c, 0)} rooms)" for c, v in r["category_terms"].items())
        lines += [f"## {r['building']}/{r['seed']} ({r['narrator']}): gain {r['gain']:+.1f} pts (ceiling "
                  f"{r['ceiling_gain']:+.1f}: {r['referents_mapped']} of {len(r['utterances'])} referents mapped)",
                  "", f"Per category (with − without, pts): {terms}.", "",
                  "| utterance | kind | said in | referent (nodes) | factors: node→region (rooms) ρ | nodes under | "
                  "changed (→right / from right) | Δcos referent / other |", "|---|---|---|---|---|---|---|---|"]
        for u in r["utterances"]:
            fs = "; ".join(f"{f['node']}→R{f['region']} ({', '.join(f'{k}:{n}' for k, n in f['region_rooms'].items())}) "
                           f"{f['rho']:.2f}" for f in u["factors"]) or "none"
            lines.append(f"| {u['text']} | {u['kind']} {u['relation'] or ''} | {u['said_in']} | {u['referent']} "
                         f"({u['referent_nodes']}) | {fs} | {u['nodes_under']} | {u['changed']} "
                         f"({u['changed_to_right']} / {u['changed_from_right']}) | "
                         f"{u['delta_cos_referent']:+.2f} / {u['delta_cos_other']:+.2f} |")
            tot["utterances"] += 1
            tot["referent_unmapped"] += u["referent_nodes"] == 0
            tot["no_factor"] += not u["factors"]
            tot["changed"] += u["changed"]
            tot["to_right"] += u["changed_to_right"]
            tot["from_right"] += u["changed_from_right"]
        moved = [x for x in r["rooms"] if abs(x["with"] - x["without"]) >= 0.005]
        lines += ["", "Rooms whose accuracy moved: " + (", ".join(
            f"{x['room']} ({x['category']}, {x['nodes']} n{', named' if x['named'] else ''}) "
            f"{100 * x['without']:.0f}→{100 * x['with']:.0f} %" for x in moved) or "none") + ".", ""]
    lines += ["## Totals", "", f"{tot['utterances']} utterances ({tot['referent_unmapped']} about a room with no node in "
              f"the map), {tot['no_factor']} with no factor in the ML particle; "
              f"{tot['changed']} nodes changed their most likely category ({tot['to_right']} to the right one, "
              f"{tot['from_right']} away from it). Mean gain {np.mean([r['gain'] for r in rows]):+.1f} pts; the ceiling "
              f"(each mapped referent's room right, nothing else moved) {np.mean([r['ceiling_gain'] for r in rows]):+.1f}.", ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tours", default=",".join(DEFAULT_TOURS), help="building/seed,...")
    ap.add_argument("--narrator", default="third", choices=sorted(NARRATORS))
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=RESULTS / "sparse_diagnostics")
    args = ap.parse_args()
    overrides = config_overrides(args.set)
    jobs = [(t.split("/")[0], int(t.split("/")[1]), args.narrator, overrides) for t in args.tours.split(",")]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        rows = []
        for r in pool.map(diagnose_tour, jobs):
            print(f"{r['building']}/{r['seed']}: gain {r['gain']:+.1f}", flush=True)
            rows.append(r)
    write_results(args.out.with_suffix(".json"), {"narrator": args.narrator, "overrides": overrides, "tours": rows},
                  indent=1)
    text = report(rows)
    write_results(args.out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
