"""Where does segmentation fail to find the rooms? Real scans and simulated tours of held-out buildings.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.room_diagnostics [--tours real:freiburg-101,sim:office_b]
        [--seeds 0] [--particles 10] [--set SECTION.FIELD=VALUE] [--out PATH]

A tour is ``real:LOG`` (a Radish corrected log registered to its ipa plan, as
``benchmarks.mapping.radish_segmentation`` scores it), ``sim:PLAN`` (a simulated tour of an ipa plan, utterances
and appearance events removed) or ``varied:PLAN`` (the ``baseline`` tour of ``benchmarks.mapping.varied_tours``,
utterances removed: that benchmark's run without language). Each is mapped with the defaults (``--set`` overrides a field) while an observer
(``mapping.trace``, the per-lineage log of ``benchmarks.mapping.segmentation_diagnostics``) records every eq. 6
proposal and every merge; the maximum-likelihood particle's lineage is then read against the true rooms:

* **accepted cuts** by where they lie: ``at_door`` (the two sides' majority rooms differ) or ``in_room`` (same room:
  a room or corridor cut in two);
* **isolating cuts rejected** by eq. 6: proposals whose older side is mostly one room that the other side holds
  little of (a room that could have had its region), with their Nc and P;
* each accepted cut and merge also by the robot's crossings between its two sides (``door``: all through a
  passage narrower than ``doorways.width``, ``open``: one wider, ``none``: no crossing; doorways.py);
* **merges** by the rooms they join: ``same_room`` or ``distinct_rooms`` (a merge that joins two rooms), each with
  the Ncut of the two regions' partition of their union and the share of the smaller region's nodes within
  0.5-2 m of the other's (``merge_cuts``; the final estimate);
* the map's **Jaccard loss** by cause (``jaccard_loss``): room nodes outside the room's best region (``split``),
  other rooms' nodes in it joined by a merge (``merged``) or never cut off (``never_cut``);
* and on the final map: **spanning** regions (a second room holds ≥ 25 % of the region's nodes), **split** rooms
  (no region holds half of the room's nodes) and rooms with no region of their own (no region holds half the
  room's nodes with a room share of half: ``own_region`` of segmentation_diagnostics).

Writes ``benchmarks/results/room_diagnostics.{json,md}`` (``--out`` to write elsewhere).
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from pathlib import Path

import numpy as np

from benchmarks.cli import config_overrides
from benchmarks.mapping.radish_common import REGISTRATION_JSON, RESULTS, load_log, require_data
from benchmarks.mapping.radish_segmentation import transforms
from benchmarks.mapping.segmentation_diagnostics import LineageLog, own_region
from benchmarks.provenance import write_results
from mapping.config import ParticleConfig, SemmapConfig, SimulationConfig
from mapping.evaluation.map_metrics import evaluate_map
from mapping.filter.particle import Particle
from mapping.filter.regions import ncut_value
from mapping.evaluation.plan_registration import plan_truth
from mapping.io.truth import Truth
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper
from mapping.simulation.ipa_floor import ipa_floor
from mapping.simulation.simulator import simulate_tour

DIGEST = "sha256:" + "0" * 64


def tour_events(tour: str, seed: int):  # type: ignore[no-untyped-def]
    """The events and truth of ``real:LOG``, ``sim:PLAN`` or ``varied:PLAN``."""
    kind, name = tour.split(":", 1)
    if kind == "varied":
        from benchmarks.mapping.varied_tours import variant_tour

        vt = variant_tour("baseline", name, seed)
        return [e for e in vt.events if e.type != "utterance"], Truth(vt.truth)
    if kind == "real":
        require_data()
        log = load_log(name)
        tr = transforms(REGISTRATION_JSON)[name]
        floor = ipa_floor(log.plan, resolution=tr.resolution)
        return log.events, Truth(plan_truth(log.scans, floor, tr))
    sim = simulate_tour(ipa_floor(name), config=SimulationConfig(), rng=np.random.default_rng(seed))
    return [e for e in sim.events if e.type not in ("utterance", "appearance")], Truth(sim.truth)


def majority(nodes: set[int] | list[int], true: list[str]) -> tuple[str, float]:
    c = Counter(true[n] for n in nodes).most_common(1)[0]
    return c[0], c[1] / len(nodes)


def diagnose(tour: str, seed: int, particles: int, overrides: dict[str, object]) -> dict[str, object]:
    events, truth = tour_events(tour, seed)
    cfg = SemmapConfig(particles=ParticleConfig(count=particles, seed=seed)).with_overrides(overrides)
    log = LineageLog()
    mapper = SemanticGraphMapper(cfg, observers=[log])
    log.mapper = mapper
    t0 = time.perf_counter()
    mapper.run(events)
    dt = time.perf_counter() - t0
    doc = semantic_map(mapper, input_digest=DIGEST)
    metrics = evaluate_map(doc, truth)
    ml = mapper.ml_particle()  # the particle the exported map is made of (highest cumulative log-weight)
    true = [truth.at(n.t).region for n in mapper.nodes]
    cuts: Counter[str] = Counter()
    rejected: list[dict[str, object]] = []
    merges: Counter[str] = Counter()
    distinct: list[dict[str, object]] = []
    merge_cuts: list[dict[str, object]] = []
    joins: list[tuple[set[int], set[int]]] = []  # every merge's two sides, in the ML lineage's order
    passages = mapper.evidence.similarity.passages
    door = cfg.doorways.width
    crossings: Counter[str] = Counter()
    for rec in log.of(ml):
        if rec["kind"] == "bisect":
            moved = set(rec["moved"])
            kept = set(rec["members"]) - moved
            if not moved or not kept:
                continue
            (rm, sm), (rk, _) = majority(moved, true), majority(kept, true)
            iso = rm != rk and sm >= 0.5 and sum(true[n] == rm for n in kept) <= 0.25 * len(kept)
            width = passages.crossing(rec["members"], moved)
            narrow = "door" if width is not None and width < door else "open" if width is not None else "none"
            if rec["outcome"] == "accepted":
                cuts["at_door" if rm != rk else "in_room"] += 1
                crossings[f"{'at_door' if rm != rk else 'in_room'}:{narrow}"] += 1
            elif iso:
                rejected.append({"n": rec["n"], "room": rm, "moved": len(moved), "kept": len(kept), "crossing": narrow,
                                 "ncut": round(rec["ncut"], 3), "prob": round(rec["prob"], 3), "outcome": rec["outcome"]})
        else:
            pre = rec["pre"]
            for j in rec["joined"]:
                a = [n for n, r in enumerate(pre) if r == j["keep"]]
                b = [n for n, r in enumerate(pre) if r == j["absorb"]]
                if not a or not b:
                    continue
                (ra, _), (rb, _) = majority(a, true), majority(b, true)
                kind = "same_room" if ra == rb else "distinct_rooms"
                merges[kind] += 1
                joins.append((set(a), set(b)))
                width = passages.crossing([*a, *b], b)
                crossings[f"merge_{kind}:" + ("door" if width is not None and width < door else
                                              "open" if width is not None else "none")] += 1
                ncut = union_ncut(mapper, ml, a, b)
                merge_cuts.append({"kind": kind, "test": j["test"], "ncut": round(ncut, 3), "sizes": [len(a), len(b)],
                                   "colocated": {str(r): colocated(ml, a, b, r) for r in (0.5, 1.0, 1.5, 2.0)}})
                if kind == "distinct_rooms":
                    distinct.append({"n": rec["n"], "keep": ra, "absorb": rb, "sizes": [len(a), len(b)],
                                     "test": j["test"], "finish": rec["at_finish"], "ncut": round(ncut, 3)})
    region_of = tuple(ml.topology.region_of)
    rooms = sorted(set(true))
    loss = jaccard_loss(region_of, true, joins)
    spanning = []
    for g, members in ml.topology.members.items():
        if not members:
            continue
        c = Counter(true[n] for n in members).most_common()
        if len(c) > 1 and c[1][1] >= 0.25 * len(members):
            spanning.append({"region": g, "nodes": len(members), "rooms": dict(c[:4])})
    split, no_own = [], []
    for room in rooms:
        nodes = {n for n, r in enumerate(true) if r == room}
        best = Counter(region_of[n] for n in nodes).most_common(1)[0][1]
        if best < 0.5 * len(nodes):
            split.append({"room": room, "nodes": len(nodes), "regions": len({region_of[n] for n in nodes})})
        if own_region(region_of, nodes) is None:
            no_own.append({"room": room, "nodes": len(nodes), "visits": _visits(sorted(nodes))})
    return {
        "tour": tour, "seed": seed, "particles": particles, "nodes": metrics.nodes, "true_rooms": metrics.true_regions,
        "regions": metrics.map_regions, "jaccard": metrics.segmentation_accuracy, "S_c": metrics.topology.compactness,
        "ceiling_S_c": metrics.ceiling.compactness, "topological_error": metrics.topology.topological_error,
        "ms_per_node": round(1000 * dt / max(metrics.nodes, 1), 1),
        "jaccard_by_room": {r.region: round(r.segmentation_accuracy, 3) for r in metrics.by_region},
        "cuts": dict(cuts), "crossings": dict(crossings), "isolating_rejected": rejected, "merges": dict(merges), "distinct_merges": distinct,
        "merge_cuts": merge_cuts, "jaccard_loss": loss,
        "spanning": spanning, "split_rooms": split, "no_own_region": no_own,
    }


def union_ncut(mapper: SemanticGraphMapper, p: Particle, a: list[int], b: list[int]) -> float:
    """Shi & Malik's Ncut of the partition (a, b) of the two merged regions' nodes by the bisection's similarity
    (the particle's final estimate): what eq. 6 would have seen had the union been cut back along the boundary."""
    nodes = [*a, *b]
    k = len(nodes)
    w = np.eye(k)
    for i in range(k):
        for j in range(i + 1, k):
            w[i, j] = w[j, i] = mapper.evidence.similarity.peek(nodes[i], nodes[j], p.est)
    return ncut_value(w, np.arange(k) >= len(a))


def jaccard_loss(region_of: tuple[int, ...], true: list[str], joins: list[tuple[set[int], set[int]]]) -> dict[str, float]:
    """The map's Jaccard loss (points: 100 × mean over rooms of 1 − J_room, J_room the room's best region's
    Jaccard) by cause: ``split`` (room nodes outside the best region), ``merged`` (other rooms' nodes in it that a
    merge of the lineage joined to the room's: they were in one side of a merge and nodes of the room in the other)
    and ``never_cut`` (other rooms' nodes in it that no merge brought: the room was never cut off from them)."""
    rooms = sorted(set(true))
    out = {"split": 0.0, "merged": 0.0, "never_cut": 0.0}
    for room in rooms:
        nodes = {n for n, r in enumerate(true) if r == room}
        best, best_j = None, -1.0
        for g in {region_of[n] for n in nodes}:
            members = {n for n, r in enumerate(region_of) if r == g}
            j = len(members & nodes) / len(members | nodes)
            if j > best_j:
                best, best_j = members, j
        assert best is not None
        union = len(best | nodes)
        extra = best - nodes
        merged = {x for x in extra if any((x in a and nodes & b & best) or (x in b and nodes & a & best) for a, b in joins)}
        out["split"] += len(nodes - best) / union
        out["merged"] += len(merged) / union
        out["never_cut"] += len(extra - merged) / union
    return {k: round(100 * v / len(rooms), 1) for k, v in out.items()}


def colocated(p: Particle, a: list[int], b: list[int], radius: float) -> float:
    """The share of the smaller region's nodes within ``radius`` of a node of the other (the final estimate)."""
    small, large = (a, b) if len(a) <= len(b) else (b, a)
    d = np.hypot(*(p.est[small, None, :2] - p.est[None, large, :2]).transpose(2, 0, 1))
    return round(float((d.min(axis=1) <= radius).mean()), 3)


def _visits(nodes: list[int]) -> list[int]:
    out: list[int] = []
    prev = -2
    for n in nodes:
        if n == prev + 1:
            out[-1] += 1
        else:
            out.append(1)
        prev = n
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tours", default="real:freiburg-101,real:freiburg-079")
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--set", action="append", default=[], help="SECTION.FIELD=VALUE (JSON value)")
    ap.add_argument("--out", type=Path, default=RESULTS / "room_diagnostics")
    args = ap.parse_args()
    overrides = config_overrides(args.set)
    rows = []
    for tour in args.tours.split(","):
        for seed in (int(s) for s in args.seeds.split(",")):
            row = diagnose(tour, seed, args.particles, overrides)
            print({k: row[k] for k in ("tour", "seed", "nodes", "true_rooms", "regions", "jaccard", "S_c",
                                       "topological_error", "cuts", "merges")}, flush=True)
            rows.append(row)
    write_results(args.out.with_suffix(".json"), rows, indent=1)
    lines = [f"# Where segmentation misses rooms ({args.particles} particles)", "",
             f"Overrides: {args.set or 'none (defaults)'}.", "",
             "| tour | seed | nodes | rooms | regions | Jaccard % | S_c / ceiling | topo err % | cuts at door / in room "
             "| isolating cuts rejected | merges same / distinct rooms | spanning regions | split rooms | rooms without own region |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        c, m = r["cuts"], r["merges"]
        lines.append(
            f"| {r['tour']} | {r['seed']} | {r['nodes']} | {r['true_rooms']} | {r['regions']} | {100 * r['jaccard']:.1f} "
            f"| {r['S_c'] / max(r['ceiling_S_c'], 1e-9):.2f} | {100 * r['topological_error']:.1f} "
            f"| {c.get('at_door', 0)} / {c.get('in_room', 0)} | {len(r['isolating_rejected'])} "
            f"| {m.get('same_room', 0)} / {m.get('distinct_rooms', 0)} | {len(r['spanning'])} | {len(r['split_rooms'])} "
            f"| {len(r['no_own_region'])} |")
    write_results(args.out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
