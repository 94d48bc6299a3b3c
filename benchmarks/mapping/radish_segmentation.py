"""Segmentation and semantics of semmap on real laser logs of real buildings with ground-truth rooms.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.radish_segmentation [--seeds 0,1,2] [--particles 10]
        [--only freiburg-079] [--registration benchmarks/results/radish_registration.json]
        [--laser-classifier freiburg-079=FILE ...] [--set SECTION.FIELD=VALUE ...]

Each Radish corrected log (``freiburg-079``, ``freiburg-101``; SLAM-corrected FLASER poses used as odometry, so
the poses are given and only segmentation and semantics are tested) is registered to its ipa plan
(``benchmarks.mapping.radish_registration``'s result file, or a fresh registration when it is absent). The plan
is loaded at the fitted metres per pixel (``ipa_floor(resolution=...)``, so room areas and the rule-based room
categories of ``docs/simulator.md`` are in true metres) and every scan gets the truth record of the room under
its registered base pose (:func:`mapping.evaluation.plan_registration.plan_truth`). The log is mapped by ``SemanticGraphMapper``
with the defaults (factor-graph layer, the built-in laser classifier on every node's scan; the log has no
utterances, so there is no language) and scored with ``evaluate_map``: segmentation Jaccard, S_c beside the
ground truth's S_c, topological error, semantic accuracy per category.

Brackets on the same nodes: **one region** (every node in one region) and **perfect segmentation** (regions =
true rooms, edges = the tour's true adjacency); both get categories from a fresh layer built as the mapper builds
its own (every ``semantics.*`` option: τ, the correlation options, ...), fed the same laser outputs (and the nodes'
odometry positions and scan extents where that layer wants them), so their semantic accuracy is what the mapper's
semantic layer allows with that segmentation. Beside them, **perfect segmentation, independent looks**: the same
perfect segmentation with Fig. 4's layer (τ = 0, each node an independent look at its region's category), which
sharpens a room's category with every scan and so is not a ceiling of the mapper's layer.
Beside them, **simulated**: a simulated tour (default ``SimulationConfig``, seed = the filter seed) of the same
plan at the fitted resolution, its utterances and simulated appearance events removed, mapped the same way.

``--laser-classifier LOG=FILE`` maps that building (real and simulated tours) with the laser model ``FILE``
(``semantics.laser_classifier``, and the brackets' outputs) instead of the built-in one: a model trained without
the building (``benchmarks.mapping.radish_laser_classifier --save-folds``), so its figures are held out. ``--set`` overrides a config field for every map (real and simulated tours),
after ``--profile NAME``'s (docs/config.md, "Profiles").

Writes ``benchmarks/results/radish_segmentation.{json,md}``.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from benchmarks.cli import config_overrides, profile_option
from benchmarks.mapping.radish_common import (
    BUILDINGS,
    REGISTRATION_JSON,
    RESULTS,
    RealLog,
    load_log,
    plan_occupied,
    require_data,
    transform_from_json,
)
from benchmarks.provenance import read_results, write_results
from mapping.config import ParticleConfig, SemanticsConfig, SemmapConfig, SimulationConfig
from mapping.evaluation.map_metrics import MapMetrics, evaluate_map
from mapping.evaluation.node_truth import truth_region_edges
from mapping.evaluation.plan_registration import PlanTransform, plan_truth, register_to_plan, scan_endpoints
from mapping.io.truth import Truth
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantic_map import SCHEMA, SemanticMap
from mapping.semantics import FactorGraphSemantics, default_semantic_model
from mapping.semantics.builtin import default_laser_classifier, semantic_layer_factory
from mapping.semantics.laser_features import model_features
from mapping.semantics.region_extent import scan_extent
from mapping.semantics.scene_classifier import load_classifier
from mapping.simulation.ipa_floor import ipa_floor
from mapping.simulation.simulator import simulate_tour

DIGEST = "sha256:" + "0" * 64


def transforms(path: Path) -> dict[str, PlanTransform]:
    """The registration of every building: from ``path`` when it holds it, else computed now."""
    have = {r["log"]: transform_from_json(r) for r in read_results(path)} if path.is_file() else {}
    for name, plan in BUILDINGS.items():
        if name not in have:
            print(f"{name}: no registration in {path}, registering now", flush=True)
            have[name] = register_to_plan(scan_endpoints(load_log(name).scans), plan_occupied(plan)).transform
    return have


def bracket_map(doc: SemanticMap, assign: list[int], edges: set[tuple[int, int]], laser: list[dict[str, float]], *,
                semantics: SemanticsConfig | None = None, positions: list[tuple[float, float]] | None = None,
                extents: list[float] | None = None) -> SemanticMap:
    """``doc``'s nodes regrouped by ``assign``, with categories from a fresh layer fed the nodes' laser outputs: the
    layer ``semantics`` configures (the mapper's own, every ``semantics.*`` option, given the nodes' odometry
    ``positions`` and scan ``extents`` where it wants them) or, ``None``, Fig. 4's independent looks (τ = 0)."""
    layer = (FactorGraphSemantics(default_semantic_model()) if semantics is None
             else semantic_layer_factory(semantics)())
    assert isinstance(layer, FactorGraphSemantics)
    for k, (g, probs) in enumerate(zip(assign, laser, strict=True)):
        if positions is not None and layer.appearance_correlation_length is not None:
            layer.observe_position(k, *positions[k])
        layer.add_node(k, g)
        layer.observe_builtin(k, "laser", probs)
        if extents is not None and layer.region_extent_cue is not None:
            layer.observe_extent(k, extents[k])
    used = sorted(set(assign))
    cats = layer.categories
    return SemanticMap.model_validate({
        "schema": SCHEMA,
        "provenance": {"version": "bench", "seed": 0, "particles": 1, "config": {}, "input": DIGEST},
        "nodes": [{"id": k, "t": n.t, "pose": list(n.pose), "region": g} for k, (n, g) in enumerate(zip(doc.nodes, assign))],
        "regions": [{"id": g, "nodes": [k for k, a in enumerate(assign) if a == g],
                     "category": dict(zip(cats, layer.category_distribution(g).tolist())), "labels": {"unknown": 1.0}}
                    for g in used],
        "region_edges": sorted({(min(a, b), max(a, b)) for a, b in edges if a != b}),
        "particles": [{"id": 0, "weight": 1.0, "log_weight": 0.0, "regions": len(used)}],
    })


def scores(m: MapMetrics) -> dict[str, object]:
    """The figures of one map: overall, per category, and the mean over non-hallway true regions."""
    rooms = [r.semantic_accuracy for r in m.by_region if r.category != "hallway"]
    halls = [r.semantic_accuracy for r in m.by_region if r.category == "hallway"]
    return {
        "regions": m.map_regions, "jaccard": m.segmentation_accuracy, "S_c": m.topology.compactness,
        "topological_error": m.topology.topological_error, "semantic": m.semantic_accuracy,
        "semantic_rooms": float(np.mean(rooms)) if rooms else None,
        "semantic_hallways": float(np.mean(halls)) if halls else None,
        "by_category": {c.category: {"regions": c.regions, "nodes": c.nodes, "jaccard": c.segmentation_accuracy,
                                     "semantic": c.semantic_accuracy} for c in m.by_category},
    }


def tour_config(*, particles: int, seed: int, laser_model: str | None = None,
                overrides: dict[str, object] | None = None) -> SemmapConfig:
    """The defaults with ``particles`` at filter ``seed``, the ``overrides`` (config fields) and, when given, the laser
    model file ``laser_model`` as ``semantics.laser_classifier`` (the other ``semantics`` overrides kept)."""
    cfg = SemmapConfig(particles=ParticleConfig(count=particles, seed=seed)).with_overrides(overrides or {})
    if laser_model is None:
        return cfg
    return cfg.model_copy(update={"semantics": cfg.semantics.model_copy(update={"laser_classifier": laser_model})})


def score_tour(events, truth: Truth, *, particles: int, seed: int, laser_model: str | None = None,  # type: ignore[no-untyped-def]
               overrides: dict[str, object] | None = None) -> dict[str, object]:
    """Map ``events`` with the defaults (``laser_model``: that laser model file; ``overrides``: config fields);
    score it and its two brackets on the same nodes."""
    cfg = tour_config(particles=particles, seed=seed, laser_model=laser_model, overrides=overrides)
    t0 = time.perf_counter()
    mapper = SemanticGraphMapper(cfg).run(events)
    dt = time.perf_counter() - t0
    doc = semantic_map(mapper, input_digest=DIGEST)
    method = evaluate_map(doc, truth)
    clf = default_laser_classifier() if laser_model is None else load_classifier(laser_model)
    by_id = {n.id: n for n in mapper.nodes}
    order = [n.id for n in doc.nodes]
    scans = [by_id[i].scan for i in order]
    laser = [clf.probs_dict(model_features(s.ranges, s.angles(), range_max=s.range_max, names=clf.feature_names))
             for s in scans]
    # The mapper's own layer as it was fed: odometry positions, scan extents (each only where the layer wants it).
    own = {"semantics": cfg.semantics, "positions": [(float(by_id[i].odom[0]), float(by_id[i].odom[1])) for i in order],
           "extents": None if (cue := mapper.particles[0].semantics.region_extent_cue) is None else
           [scan_extent(s.ranges, s.angle_increment, s.range_min, cue.clip) for s in scans]}
    true = [truth.at(n.t).region for n in doc.nodes]
    ids = {g: k for k, g in enumerate(sorted(set(true)))}
    perfect_edges = {(ids[a], ids[b]) for a, b in truth_region_edges(truth) if a in ids and b in ids}
    perfect_assign = [ids[g] for g in true]
    one = evaluate_map(bracket_map(doc, [0] * len(order), set(), laser, **own), truth)  # type: ignore[arg-type]
    perfect = evaluate_map(bracket_map(doc, perfect_assign, perfect_edges, laser, **own), truth)  # type: ignore[arg-type]
    independent = evaluate_map(bracket_map(doc, perfect_assign, perfect_edges, laser), truth)
    return {
        "nodes": method.nodes, "true_regions": method.true_regions, "ceiling_S_c": method.ceiling.compactness,
        "ms_per_node": round(1000 * dt / max(method.nodes, 1), 1),
        "method": scores(method), "one_region": scores(one), "perfect": scores(perfect),
        "perfect_independent_looks": scores(independent),
        "true_categories": dict(sorted(defaultdict(int, {c.category: c.regions for c in method.by_category}).items())),
    }


def real_row(log: RealLog, tr: PlanTransform, *, particles: int, seed: int, laser_model: str | None = None,
             overrides: dict[str, object] | None = None) -> dict[str, object]:
    floor = ipa_floor(log.plan, resolution=tr.resolution)
    records = plan_truth(log.scans, floor, tr)
    snapped = [r.snap_m for r in records if r.snap_m > 0]  # type: ignore[attr-defined]
    row = score_tour(log.events, Truth(records), particles=particles, seed=seed, laser_model=laser_model,
                     overrides=overrides)
    return {"log": log.name, "plan": log.plan, "kind": "real", "seed": seed, "resolution": tr.resolution,
            "scans": len(records), "scans_off_rooms": len(snapped),
            "max_snap_m": max(snapped) if snapped else 0.0, **row}


def simulated_row(log: RealLog, tr: PlanTransform, *, particles: int, seed: int, laser_model: str | None = None,
                  overrides: dict[str, object] | None = None) -> dict[str, object]:
    floor = ipa_floor(log.plan, resolution=tr.resolution)
    tour = simulate_tour(floor, config=SimulationConfig(), rng=np.random.default_rng(seed))
    events = [e for e in tour.events if e.type not in ("utterance", "appearance")]
    row = score_tour(events, Truth(tour.truth), particles=particles, seed=seed, laser_model=laser_model,
                     overrides=overrides)
    return {"log": log.name, "plan": log.plan, "kind": "simulated", "seed": seed, "resolution": tr.resolution,
            "scans": len(tour.truth), **row}


def run_job(job: tuple[str, PlanTransform, str, int, int, str | None, dict[str, object]]) -> dict[str, object]:
    name, tr, kind, seed, particles, laser_model, overrides = job
    make = real_row if kind == "real" else simulated_row
    row = make(load_log(name), tr, particles=particles, seed=seed, laser_model=laser_model, overrides=overrides)
    if laser_model is not None:
        row["laser_classifier"] = laser_model
    print({k: v for k, v in row.items() if k not in ("one_region", "perfect", "perfect_independent_looks")}, flush=True)
    return row


def pct(v: object) -> str:
    return "–" if v is None else f"{100 * float(v):.1f}"  # type: ignore[arg-type]


def table(rows: list[dict]) -> list[str]:  # type: ignore[type-arg]
    lines = [
        "| building | tour | seed | nodes | true rooms (visited) | map regions | Jaccard % [one; perfect] | S_c [one; perfect] "
        "| topo err % [one; perfect] | semantic % all [one; perfect] | semantic % rooms (non-hallway) [one; perfect] "
        "| semantic % hallways [one; perfect] | rooms % perfect, indep. | ms/node |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        m, o, p = r["method"], r["one_region"], r["perfect"]

        def tri(key: str, f=pct) -> str:  # type: ignore[no-untyped-def]
            return f"{f(m[key])} [{f(o[key])}; {f(p[key])}]"

        def num(v: object) -> str:
            return f"{float(v):.3f}"  # type: ignore[arg-type]

        lines.append(
            f"| {r['plan']} | {r['kind']} | {r['seed']} | {r['nodes']} | {r['true_regions']} | {m['regions']} | {tri('jaccard')} "
            f"| {tri('S_c', num)} | {tri('topological_error')} | {tri('semantic')} | {tri('semantic_rooms')} "
            f"| {tri('semantic_hallways')} | {pct(r['perfect_independent_looks']['semantic_rooms'])} | {r['ms_per_node']} |"
        )
    return lines


def category_table(rows: list[dict]) -> list[str]:  # type: ignore[type-arg]
    lines = ["| building | tour | seed | category | true regions | nodes | Jaccard % | semantic % [one; perfect] |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        for c, v in r["method"]["by_category"].items():
            o = r["one_region"]["by_category"].get(c, {})
            p = r["perfect"]["by_category"].get(c, {})
            lines.append(f"| {r['plan']} | {r['kind']} | {r['seed']} | {c} | {v['regions']} | {v['nodes']} | {pct(v['jaccard'])} "
                         f"| {pct(v['semantic'])} [{pct(o.get('semantic'))}; {pct(p.get('semantic'))}] |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default="", help="comma-separated subset of " + ",".join(BUILDINGS))
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--no-simulated", action="store_true", help="skip the simulated tours of the same plans")
    ap.add_argument("--registration", type=Path, default=REGISTRATION_JSON)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=RESULTS / "radish_segmentation")
    ap.add_argument("--laser-classifier", action="append", default=[], metavar="LOG=FILE",
                    help="map building LOG with laser model FILE (repeatable)")
    ap.add_argument("--set", action="append", default=[], help="SECTION.FIELD=VALUE (JSON value), every map")
    profile_option(ap)
    args = ap.parse_args()
    overrides = config_overrides(args.set, profile=args.profile)
    models = dict(a.split("=", 1) for a in args.laser_classifier)
    unknown = sorted(set(models) - set(BUILDINGS))
    if unknown:
        raise SystemExit(f"--laser-classifier: {unknown[0]}: not one of {', '.join(BUILDINGS)}")
    require_data()
    names = [n for n in BUILDINGS if not args.only or n in args.only.split(",")]
    seeds = [int(s) for s in args.seeds.split(",")]
    trs = transforms(args.registration)
    kinds = ["real"] if args.no_simulated else ["real", "simulated"]
    jobs = [(n, trs[n], k, s, args.particles, models.get(n), overrides) for n in names for s in seeds for k in kinds]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        rows = list(pool.map(run_job, jobs))
    write_results(args.out.with_suffix(".json"), rows, indent=1)
    real = [r for r in rows if r["kind"] == "real"]

    def mean(key: str, part: str = "method") -> str:
        vals = [r[part][key] for r in real if r[part][key] is not None]
        return pct(np.mean(vals)) if vals else "–"

    lines = [
        f"# semmap on real laser logs with ground-truth rooms ({args.particles} particles, seeds {args.seeds})", "",
        "Radish corrected logs (SLAM-corrected poses as odometry: segmentation and semantics only, no language) registered "
        "to their ipa plans (`radish_registration.md`); per-scan truth = the plan's room under the registered base pose; "
        "room categories from the plan by the simulator's geometric rule (`docs/simulator.md`) at the fitted m/px. "
        "Brackets: [one region; perfect segmentation] on the same nodes, categories from a fresh layer built as the "
        "mapper's own (every `semantics.*` option) given the same laser outputs; `indep.` = perfect segmentation with "
        "Fig. 4's independent looks (τ = 0). `simulated` = a simulated tour of the same plan at the same m/px, appearance events "
        "and utterances removed (the built-in laser classifier on simulated scans).", "",
        *(["Laser model instead of the built-in one: " + "; ".join(f"{n}: `{m}`" for n, m in models.items()) + ".", ""]
          if models else []),
        *([f"Config profile: {args.profile}.", ""] if args.profile != "paper" else []),
        *([f"Config overrides: {args.set}.", ""] if args.set else []),
        *table(rows), "",
        f"Real logs, mean over buildings and seeds: Jaccard {mean('jaccard')} % (one region {mean('jaccard', 'one_region')}, "
        f"perfect {mean('jaccard', 'perfect')}); semantic accuracy on room categories (non-hallway true regions) "
        f"{mean('semantic_rooms')} % (one region {mean('semantic_rooms', 'one_region')}, perfect "
        f"{mean('semantic_rooms', 'perfect')}); on hallways {mean('semantic_hallways')} %.", "",
        "## By category", "", *category_table(rows), "",
        "Semantic accuracy = cosine of the node's region category distribution with the one-hot true category, "
        "averaged per true region then per category (`mapping/evaluation/semantic_metrics.py`). The true categories "
        "are the plan's rooms categorised by the geometric rule, not surveyed room use.",
    ]
    write_results(args.out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
