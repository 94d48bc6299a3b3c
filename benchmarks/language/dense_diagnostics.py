"""Where does semantic accuracy go with dense narration? Every scored node's loss attributed to one cause (issue 19).

    OMP_NUM_THREADS=1 python -m benchmarks.language.dense_diagnostics [--buildings A,B] [--seeds 0]
        [--narrator dense] [--particles 10] [--set SECTION.FIELD=VALUE ...] [--out PATH] [--from JSON ...]

Each (building, seed) is the varied test bed's ``baseline`` tour (``benchmarks.mapping.varied_tours``: the same
simulation, narrator and mapper), mapped with language. On the map's document (the ML particle, as
``mapping.evaluation.map_metrics`` scores it), a node of true room G (category c, |G| nodes, N rooms) in map region
R costs ``(1 − cos(P(C | R), e_c)) / (|G| N)`` of the tour's semantic accuracy (the metric's per-node cosine, averaged
per room then over rooms), so the costs sum to 1 − accuracy. Each node's cost goes to the first cause that holds:

* ``soft``: R's most probable category is c; the cost is the belief's spread over other categories.
* ``mixed_region``: R holds most of another room of another category than c (R spans rooms: one region, one
  category; the segmentation's loss).
* ``hallway``: c is the hallway (R mostly hallway nodes, its belief another category).
* ``never_named``: no utterance of the narration is about G (its referent).
* ``abstained``: G is named, but no utterance about G left a label factor in the ML particle (an allocentric
  description the grounding abstained on, or a skipped one).
* ``misworded``: G is named and its utterances left factors, but none of a word of category c: the grounding
  read the narrator's word for G as another category.
* ``mass_elsewhere``: G is named, a factor of a word of c from an utterance about G exists, but no label factor
  of a word of category c sits on a node of R: the named mass landed in other regions (the report gives, per
  utterance, the true rooms and distances of its anchors).
* ``outvoted``: a label factor of a word of c sits on R and R still believes another category:
  ``outvoted_by_labels`` when factors of other categories' words on R outweigh it (Σ ρ), else
  ``outvoted_by_appearance``.

Per utterance about a room the report also gives where its factors are at the end (ML particle): on a node of a
region mostly of the room (``on_room``), elsewhere, or nowhere (skipped / abstained).

The report's ``ceiling`` column is the accuracy the tour would reach if a label of the room's category on its region
could never be outvoted by appearance: the accuracy plus the ``outvoted_by_appearance`` loss (those nodes at cosine
1), an upper bound of what bounding the appearance factor in labelled regions can give.

Two brackets of the same run, no mapping: ``hard``, the accuracy when each node scores 1 if its region's most
probable category is its room's and 0 otherwise (what the ``soft`` cause costs: the metric's cosine against an
argmax reading); ``perfect_segmentation``, the accuracy of the ML particle's own semantic layer (its appearance
messages and the label factors on the nodes where the grounding put them) with every node moved into a region
per true room (:func:`perfect_segmentation_beliefs`): what the same evidence gives with the segmentation made right.

Writes ``benchmarks/results/language_dense_diagnostics.{json,md}`` (``--out`` elsewhere; needed with ``--set``).
``--from A.json B.json`` reports the tours of earlier result files together (nothing is mapped).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import Counter, defaultdict
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.cli import int_ranges, overrides_needing_out
from benchmarks.language.narrators import NARRATORS, narrate_variant
from benchmarks.mapping.varied_tours import BUILDINGS, DIGEST, narrated_events, variant_tour
from benchmarks.provenance import RESULTS, read_results, write_results
from mapping.config import LanguageConfig, ParticleConfig, SemmapConfig
from mapping.evaluation.map_metrics import evaluate_map
from mapping.evaluation.node_truth import node_truth
from mapping.evaluation.semantic_metrics import cosine_to_one_hot
from mapping.io.truth import Truth
from mapping.language.labels import resolve_label
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper

#: Causes in the order they are tested (the module docstring).
CAUSES = ("soft", "mixed_region", "hallway", "never_named", "abstained", "misworded", "mass_elsewhere",
          "outvoted_by_labels", "outvoted_by_appearance")


def _word_category(sem: Any, word: str) -> str | None:
    """The category whose words hold ``word`` (a grown label: the category it was tied to)."""
    cats = getattr(getattr(sem, "model", None), "categories", {})
    for c, words in cats.items():
        if word in words:
            return str(c)
    lab = resolve_label(sem, word)
    return lab.category if lab is not None else None


def _members(region_of: Mapping[int, int]) -> dict[int, list[int]]:
    out: dict[int, list[int]] = defaultdict(list)
    for n, r in region_of.items():
        out[r].append(n)
    return out


def attribute(*, room_of: Mapping[int, str], room_category: Mapping[str, str], region_of: Mapping[int, int],
              beliefs: Mapping[int, Mapping[str, float]], named: set[str],
              labels_on_region: Mapping[int, Mapping[str, float]],
              named_words: Mapping[str, set[str]] | None = None) -> tuple[dict[int, str], dict[int, float]]:
    """Each node's cause (:data:`CAUSES`, the module docstring's order) and its cost, the share of the map's semantic
    accuracy it loses: (1 − cos(P(C | its region), e_c)) / (|its room| · rooms), so the costs sum to 1 − the
    accuracy of ``mapping.evaluation.semantic_metrics``. ``room_of`` / ``region_of``: node → true room / map region;
    ``beliefs``: region → P(C); ``named``: rooms some utterance is about; ``labels_on_region``: region → category →
    Σ ρ of the label factors on its nodes whose word is of that category; ``named_words``: named room → the categories
    of the words of the factors its utterances left (empty: they left none); without it ``abstained`` and
    ``misworded`` are not told apart from ``mass_elsewhere``."""
    size = Counter(room_of.values())
    members = _members(region_of)
    majority = {r: Counter(room_of[n] for n in ns).most_common(1)[0][0] for r, ns in members.items()}
    cause: dict[int, str] = {}
    cost: dict[int, float] = {}
    for n, g in room_of.items():
        c, r = room_category[g], region_of[n]
        dist = beliefs[r]
        labs = labels_on_region.get(r, {})
        cost[n] = (1.0 - cosine_to_one_hot(dist, c)) / (size[g] * len(size))
        if dist and max(dist, key=lambda k: dist[k]) == c:
            cause[n] = "soft"
        elif majority[r] != g and room_category[majority[r]] != c:
            cause[n] = "mixed_region"
        elif c == "hallway":
            cause[n] = "hallway"
        elif g not in named:
            cause[n] = "never_named"
        elif named_words is not None and not named_words.get(g):
            cause[n] = "abstained"
        elif named_words is not None and c not in named_words[g]:
            cause[n] = "misworded"
        elif labs.get(c, 0.0) <= 0.0:
            cause[n] = "mass_elsewhere"
        elif sum(v for k, v in labs.items() if k != c) > labs[c]:
            cause[n] = "outvoted_by_labels"
        else:
            cause[n] = "outvoted_by_appearance"
    return cause, cost


def perfect_segmentation_beliefs(sem: Any, room_of: Mapping[int, str]) -> dict[str, dict[str, float]]:
    """True room → P(C) of a copy of the semantic layer ``sem`` (a ``FactorGraphSemantics``) with every node of
    ``room_of`` moved into one region per true room (``split``: each side recomputed from its nodes' own appearance
    messages and label factors, so the labels stay on the nodes the grounding chose). Room regions take ids above
    every region of ``sem``."""
    layer = sem.copy()
    rooms = sorted(set(room_of.values()))
    base = max([int(r) for r in (layer.region_of(n) for n in room_of) if r is not None], default=0) + 1
    new_id = {g: base + k for k, g in enumerate(rooms)}
    moves: dict[tuple[int, str], list[int]] = defaultdict(list)
    for n, g in room_of.items():
        r = layer.region_of(n)
        if r is None:
            raise ValueError(f"node {n} is not in the semantic layer")
        moves[(int(r), g)].append(n)
    for (r, g), nodes in sorted(moves.items()):
        layer.split(r, new_id[g], nodes)
    return {g: dict(zip(layer.categories, (float(v) for v in layer.category_distribution(new_id[g])), strict=True))
            for g in rooms}


def room_mean_accuracy(room_of: Mapping[int, str], room_category: Mapping[str, str],
                       belief_of_node: Mapping[int, Mapping[str, float]], *, hard: bool = False) -> float:
    """The metric's accuracy (per node, mean per room, mean over rooms) of the node beliefs ``belief_of_node``;
    ``hard``: a node scores 1 when its belief's most probable category is its room's, else 0."""
    per_room: dict[str, list[float]] = defaultdict(list)
    for n, g in room_of.items():
        p, c = belief_of_node[n], room_category[g]
        per_room[g].append(float(bool(p) and max(p, key=lambda k: p[k]) == c) if hard else cosine_to_one_hot(p, c))
    return float(np.mean([np.mean(v) for v in per_room.values()]))


def _appearance(sem: Any, node: int) -> str:
    """The appearance class a node's own classifier outputs favour (``-`` without any)."""
    e = np.asarray(sem.node_evidence(node))
    return str(sem.model.appearance_classes[int(np.argmax(e))]) if e.size and np.ptp(e) > 0 else "-"


def diagnose_tour(building: str, seed: int, *, narrator: str = "dense", particles: int = 10,
                  overrides: dict[str, object] | None = None,
                  layer_view: Callable[[Any, Mapping[int, int], Mapping[int, str], Mapping[str, str]], Any] | None = None
                  ) -> dict[str, Any]:
    """Map one varied tour with ``narrator``'s utterances and attribute every node's loss (module docstring).
    ``layer_view(semantic layer, node → map region, node → true room, true room → category)`` of the ML particle is
    kept under the row's ``layer_view`` (e.g. ``benchmarks.language.appearance_outvoting``)."""
    tour = variant_tour("baseline", building, seed)
    truth = Truth(tour.truth)
    rng = np.random.default_rng([seed, sum(map(ord, building)), sum(map(ord, narrator))])
    said = narrate_variant(tour, NARRATORS[narrator], rng)
    events = narrated_events(tour, building, seed, narrator)
    cfg = SemmapConfig(particles=ParticleConfig(count=particles, seed=seed),
                       language=LanguageConfig(enabled=True)).with_overrides(dict(overrides or {}))
    mapper = SemanticGraphMapper(cfg).run(events)
    doc = semantic_map(mapper, input_digest=DIGEST)
    metrics = evaluate_map(doc, truth)
    nt = node_truth(doc, truth)
    p = mapper.ml_particle()
    sem = p.semantics
    cats = {r.id: r.category for r in doc.regions}
    region_of = {int(i): int(r) for i, r in zip(nt.node_ids, nt.map_regions, strict=True)}
    room_of = {int(i): g for i, g in zip(nt.node_ids, nt.true_regions, strict=True)}
    cat_of_room = dict(zip(nt.true_regions, nt.true_categories, strict=True))
    pos = {int(i): nt.true_poses[k, :2] for k, i in enumerate(nt.node_ids)}
    members = _members(region_of)
    region_room = {r: Counter(room_of[n] for n in ns).most_common(1)[0][0] for r, ns in members.items()}
    # Every label factor at the end: (utterance index, node, word, its category, ρ).
    factors = []
    for k in range(len(mapper.utterances)):
        for _, node, word, rho in sem.label_factors(f"utterance:{k}"):
            factors.append((k, node, word, _word_category(sem, word), rho))
    on_region: dict[int, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    for _, node, _, wc, rho in factors:
        if node in region_of and wc is not None:
            on_region[region_of[node]][wc] += rho
    # The utterances, matched to their truth records by order (both in time order).
    texts = [e.text for e, _ in mapper.utterances]
    if texts != [t for _, t, _ in said]:
        raise RuntimeError(f"{building}/{seed}: the mapper's utterances and the narration truth are out of step")
    named: dict[str, list[int]] = defaultdict(list)
    for k, (_, _, rec) in enumerate(said):
        named[rec["referent"]].append(k)
    rooms = sorted(set(nt.true_regions))
    words_of_room = {g: {wc for kk, _, _, wc, _ in factors if kk in ks and wc is not None}
                     for g, ks in named.items() if ks}
    node_cause, node_cost = attribute(room_of=room_of, room_category=cat_of_room, region_of=region_of, beliefs=cats,
                                      named={g for g, ks in named.items() if ks}, labels_on_region=on_region,
                                      named_words=words_of_room)
    perfect = perfect_segmentation_beliefs(sem, room_of)
    brackets = {
        "hard": room_mean_accuracy(room_of, cat_of_room, {n: cats[r] for n, r in region_of.items()}, hard=True),
        "perfect_segmentation": room_mean_accuracy(room_of, cat_of_room, {n: perfect[g] for n, g in room_of.items()}),
        "perfect_segmentation_hard": room_mean_accuracy(room_of, cat_of_room, {n: perfect[g] for n, g in room_of.items()},
                                                        hard=True)}
    loss: dict[str, float] = defaultdict(float)
    loss_by_cat: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    per_room = []
    for g in rooms:
        c = cat_of_room[g]
        nodes = [n for n in region_of if room_of[n] == g]
        causes: Counter[str] = Counter()
        room_loss: dict[str, float] = defaultdict(float)
        for n in nodes:
            loss[node_cause[n]] += node_cost[n]
            loss_by_cat[c][node_cause[n]] += node_cost[n]
            room_loss[node_cause[n]] += node_cost[n]
            causes[node_cause[n]] += 1
        regs = Counter(region_of[n] for n in nodes)
        utts = []
        for k in named.get(g, []):
            rec = said[k][2]
            mine = [(node, rho) for kk, node, _, _, rho in factors if kk == k]
            said_node = mapper.utterances[k][1]
            land = []
            for node, rho in mine:
                room = room_of.get(node)
                d = min(float(np.linalg.norm(pos[node] - pos[m])) for m in nodes) if nodes and node in pos else math.nan
                land.append({"node": node, "rho": round(rho, 3), "room": room, "region": region_of.get(node),
                             "region_room": region_room.get(region_of.get(node, -1)), "m_from_room": round(d, 2)})
            on_room = sum(x["rho"] for x in land if x["region_room"] == g)
            utts.append({"k": k, "kind": rec["kind"], "relation": rec["relation"], "text": rec["text"],
                         "said_in": room_of.get(said_node), "factors": land, "on_room": round(on_room, 3),
                         "elsewhere": round(sum(x["rho"] for x in land) - on_room, 3)})
        per_room.append({"room": g, "category": c, "nodes": len(nodes), "accuracy": next(
            q.semantic_accuracy for q in metrics.by_region if q.region == g),
            "regions": [{"region": r, "nodes": k, "of": len(members[r]), "majority_room": region_room[r],
                         "belief": dict(sorted(((x, round(v, 3)) for x, v in cats[r].items()), key=lambda kv: -kv[1])[:3]),
                         "appearance": dict(Counter(_appearance(sem, n) for n in members[r])),
                         "labels": [(kk, w, round(rho, 3)) for kk, node, w, _, rho in factors
                                    if region_of.get(node) == r]} for r, k in regs.most_common()],
            "causes": dict(causes), "loss": dict(room_loss), "named": bool(named.get(g)), "word_categories": sorted(words_of_room.get(g, ())),
            "perfect_segmentation": {"belief": dict(sorted(((x, round(v, 3)) for x, v in perfect[g].items()),
                                                           key=lambda kv: -kv[1])[:3]),
                                     "accuracy": round(cosine_to_one_hot(perfect[g], c), 3)},
            "utterances": utts})
    flat = [u for room in per_room for u in room["utterances"]]
    view = {} if layer_view is None else {"layer_view": layer_view(sem, region_of, room_of, cat_of_room)}
    return {**view, "building": building, "seed": seed, "narrator": narrator, "nodes": len(region_of), "rooms": len(rooms),
            "regions": len(doc.regions), "utterances": len(said), "semantic_accuracy": metrics.semantic_accuracy,
            "jaccard": metrics.segmentation_accuracy, "loss": {k: loss.get(k, 0.0) for k in CAUSES},
            "brackets": brackets,
            "loss_by_category": {c: dict(v) for c, v in loss_by_cat.items()},
            "utterance_mass": {"on_room": sum(u["on_room"] for u in flat), "elsewhere": sum(u["elsewhere"] for u in flat),
                               "none": sum(not u["factors"] for u in flat),
                               "egocentric_elsewhere": sum(u["elsewhere"] for u in flat if u["kind"] == "egocentric"),
                               "allocentric_elsewhere": sum(u["elsewhere"] for u in flat if u["kind"] == "allocentric")},
            "rooms_detail": per_room}


def where_mass(row: Mapping[str, Any]) -> dict[tuple[str, str], float]:
    """(kind, where) → Σ ρ of one tour's factors of utterances about a room: on a region mostly of the room
    (``on_room``), on a node of the room in a region mostly of another (``room_node_other_region``), on a node of
    another room (``other_room``)."""
    out: dict[tuple[str, str], float] = defaultdict(float)
    for room in row["rooms_detail"]:
        for u in room["utterances"]:
            for f in u["factors"]:
                where = ("on_room" if f["region_room"] == room["room"] else
                         "room_node_other_region" if f["room"] == room["room"] else "other_room")
                out[(u["kind"], where)] += f["rho"]
    return out


#: Room-level buckets of :func:`room_view`, in its order.
ROOM_BUCKETS = ("hallways", "never_named", "abstained_only", "named_other_region", "named_rest")


def room_view(row: Mapping[str, Any]) -> dict[str, float]:
    """One tour's loss (share of its accuracy) by whole rooms: each room loses (1 − its accuracy) / rooms, given to
    ``hallways``; ``never_named`` (no utterance about it); ``abstained_only`` (every utterance about it left no
    factor); else split by its nodes' causes into ``named_other_region`` (``mixed_region`` nodes, by node count)
    and ``named_rest``. Unlike the node causes, a room whose region's argmax is right by a tie still counts as
    never named or abstained here."""
    out = dict.fromkeys(ROOM_BUCKETS, 0.0)
    for r in row["rooms_detail"]:
        lost = (1.0 - r["accuracy"]) / row["rooms"]
        if r["category"] == "hallway":
            out["hallways"] += lost
        elif not r["utterances"]:
            out["never_named"] += lost
        elif all(not u["factors"] for u in r["utterances"]):
            out["abstained_only"] += lost
        else:
            share = r["causes"].get("mixed_region", 0) / max(sum(r["causes"].values()), 1)
            out["named_other_region"] += lost * share
            out["named_rest"] += lost * (1.0 - share)
    return out


def appearance_ceiling(row: Mapping[str, Any]) -> float:
    """The tour's accuracy had no node been outvoted by appearance (module docstring, ``ceiling``)."""
    return float(row["semantic_accuracy"] + row["loss"]["outvoted_by_appearance"])


def report(rows: list[dict[str, Any]]) -> str:
    def loss(r: Mapping[str, Any], c: str) -> float:  # earlier result files lack the newer causes
        return float(r["loss"].get(c, 0.0))

    def bracket(r: Mapping[str, Any], k: str) -> str:
        v = r.get("brackets", {}).get(k)
        return "–" if v is None else f"{100 * v:.1f}"

    marks = ("hard", "perfect_segmentation", "perfect_segmentation_hard")
    head = "| building | seed | sem. % | loss (pts) | " + " | ".join(CAUSES) + " | ceiling % | hard % | perfect seg. % | perfect seg. hard % |"
    lines = ["# Dense narration: where semantic accuracy is lost (points of the tour's accuracy, per cause)", "",
             "ceiling: the accuracy with no node outvoted by appearance (a label on the room's region always wins). "
             "hard: each node 1 if its region's most probable category is right, else 0. perfect seg.: the ML "
             "particle's own evidence and label factors with one region per true room (soft, and hard).", "",
             head, "|" + "---|" * (8 + len(CAUSES))]
    tot: dict[str, float] = defaultdict(float)
    for r in rows:
        lost = 100 * sum(r["loss"].values())
        cells = " | ".join(f"{100 * loss(r, c):.1f}" for c in CAUSES)
        lines.append(f"| {r['building']} | {r['seed']} | {100 * r['semantic_accuracy']:.1f} | {lost:.1f} | {cells} | "
                     f"{100 * appearance_ceiling(r):.1f} | " + " | ".join(bracket(r, k) for k in marks) + " |")
        for c in CAUSES:
            tot[c] += loss(r, c) / len(rows)
    all_lost = sum(tot.values())
    with_b = [r for r in rows if "brackets" in r]
    lines.append(f"| mean | | {100 * np.mean([r['semantic_accuracy'] for r in rows]):.1f} | {100 * all_lost:.1f} | "
                 + " | ".join(f"{100 * tot[c]:.1f} ({100 * tot[c] / max(all_lost, 1e-9):.0f} %)" for c in CAUSES)
                 + f" | {100 * np.mean([appearance_ceiling(r) for r in rows]):.1f} | "
                 + " | ".join(f"{100 * np.mean([r['brackets'][k] for r in with_b]):.1f}" if with_b else "–"
                              for k in marks) + " |")
    lines += ["", "Per building (mean over its seeds): points lost per cause (share of the building's loss).", "",
              "| building | tours | sem. % | loss (pts) | " + " | ".join(CAUSES) + " |", "|" + "---|" * (4 + len(CAUSES))]
    for b in dict.fromkeys(r["building"] for r in rows):
        mine = [r for r in rows if r["building"] == b]
        per = {c: float(np.mean([loss(r, c) for r in mine])) for c in CAUSES}
        lost = sum(per.values())
        lines.append(f"| {b} | {len(mine)} | {100 * np.mean([r['semantic_accuracy'] for r in mine]):.1f} | "
                     f"{100 * lost:.1f} | " + " | ".join(f"{100 * per[c]:.1f} ({100 * per[c] / max(lost, 1e-9):.0f} %)"
                                                        for c in CAUSES) + " |")
    lines += ["", "Per category (mean over the tours that have it): points of the tour's accuracy lost per cause.", "",
              "| category | tours | " + " | ".join(CAUSES) + " |", "|" + "---|" * (2 + len(CAUSES))]
    cats = sorted({c for r in rows for c in r["loss_by_category"]})
    for cat in cats:
        mine = [r["loss_by_category"][cat] for r in rows if cat in r["loss_by_category"]]
        lines.append(f"| {cat} | {len(mine)} | " + " | ".join(f"{100 * np.mean([m.get(c, 0.0) for m in mine]):.1f}"
                                                          for c in CAUSES) + " |")
    lines += ["", "By whole rooms (points of the tour's accuracy; `room_view`): hallways, rooms no utterance is about, rooms "
              "whose every utterance attached nothing, and the named rooms' loss split into nodes in a region mostly of "
              "another room and the rest.", "", "| building | seed | " + " | ".join(ROOM_BUCKETS) + " |",
              "|" + "---|" * (2 + len(ROOM_BUCKETS))]
    views = [room_view(r) for r in rows]
    for r, v in zip(rows, views, strict=True):
        lines.append(f"| {r['building']} | {r['seed']} | " + " | ".join(f"{100 * v[k]:.1f}" for k in ROOM_BUCKETS) + " |")
    lines.append("| mean | | " + " | ".join(f"{100 * np.mean([v[k] for v in views]):.1f}" for k in ROOM_BUCKETS) + " |")
    lines += ["", "Utterances about a room, at the end: Σ ρ of their factors on a region mostly of the room, on a node of "
              "the room in a region mostly of another room, on a node of another room (egocentric / allocentric), and "
              "the utterances with no factor.", "",
              "| building | seed | on the room's region | room's node, other room's region | node of another room | "
              "no factor |", "|---|---|---|---|---|---|"]
    for r in rows:
        mass = where_mass(r)
        cells = " | ".join(f"{mass[('egocentric', k)]:.2f} / {mass[('allocentric', k)]:.2f}"
                           for k in ("on_room", "room_node_other_region", "other_room"))
        lines.append(f"| {r['building']} | {r['seed']} | {cells} | {r['utterance_mass']['none']} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--buildings", default=",".join(BUILDINGS[:3]))
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--narrator", default="dense", choices=sorted(NARRATORS))
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--from", dest="from_files", type=Path, nargs="*", default=[], metavar="JSON",
                    help="report the tours of earlier result files together (no mapping; needs --out)")
    args = ap.parse_args()
    overrides = overrides_needing_out(args.set, out_given=args.out is not None or bool(args.from_files))
    rows = []
    if args.from_files:  # re-report earlier results together, nothing mapped
        if args.out is None:
            raise SystemExit("--from: give --out too")
        for f in args.from_files:
            rows += read_results(f)["tours"]
    for b in args.buildings.split(",") if not args.from_files else ():
        for s in int_ranges(args.seeds):
            row = diagnose_tour(b, s, narrator=args.narrator, particles=args.particles, overrides=overrides)
            print(f"{b} seed {s}: sem {100 * row['semantic_accuracy']:.1f} %; loss "
                  + ", ".join(f"{k} {100 * v:.1f}" for k, v in row["loss"].items()), flush=True)
            rows.append(row)
    out = args.out or RESULTS / "language_dense_diagnostics"
    write_results(out.with_suffix(".json"), {"overrides": overrides, "sources": [str(f) for f in args.from_files],
                                             "tours": rows}, sys.argv)
    text = report(rows)
    write_results(out.with_suffix(".md"), text, sys.argv)
    print(text)


if __name__ == "__main__":
    main()
