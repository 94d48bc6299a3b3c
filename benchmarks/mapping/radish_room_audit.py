"""What keeps a real building's room categories low: the laser classifier's per-scan errors or the semantic
model's spread of "room" over the room sub-categories.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.radish_room_audit [--log freiburg-079] [--seeds 0,1,2]
        --laser-classifier FILE [--laser-classifier FILE ...] [--out benchmarks/results/radish_room_audit]
        [--map-cache DIR] [--region-extent-cue] [--appearance-region-correlation RHO]
        [--appearance-correlation-length L ...]

Maps the log once (``radish_segmentation``'s defaults, 10 particles; the laser model feeds only the semantic
layer, so the segmentation is the same for every laser model) and re-derives the categories on **the map's own
segmentation** (regions and region edges of the exported map, a fresh factor-graph layer per variant, as the
brackets of ``radish_segmentation`` do) and on the perfect segmentation, with each node's laser output taken from:

- each ``--laser-classifier FILE`` (the first one is also the mapper's);
- ``oracle``: the true appearance class of the node's plan room, one-hot (a classifier without per-scan errors).

Each variant is scored twice: with the fresh layer of ``radish_segmentation``'s independent-looks bracket
(``FactorGraphSemantics`` defaults: τ = 0, independent node appearances) and with **the mapper's layer settings**
(``semantics.appearance_correlation`` τ = 0.94, ``appearance_outliers`` marginal: one shared region appearance;
``radish_segmentation``'s one-region and perfect brackets use the mapper's layer).

A third layer adds a category prior P(C) (the semantic model's ``category_prior``, uniform when absent) of the
room-category frequencies of the laser training floors (never the audited building's plan): what a prior would
give, not a shipped setting. A fourth is the mapper's layer with ``semantics.category_prior = "fitted"`` (the
shipped model's ``fitted_category_prior``: room frequencies of the semantic model's own training floors, generated
floors 200–205, ``benchmarks/mapping/fit_semantic_model.py``); with no language the prior does not move the
segmentation, so on the map's segmentation it is what the mapper itself gives with the option on.

With ``--region-extent-cue`` two more layers: the mapper's layer with ``semantics.region_extent_cue = "builtin"``
(the region extent cue, ``mapping.semantics.region_extent``), alone and with the fitted prior; the cue does not move
the segmentation either, so on the map's segmentation these too are what the mapper gives with the option on.

With ``--appearance-region-correlation RHO`` one more: the mapper's layer with ``semantics.appearance_region_correlation
= RHO`` (a region's node appearance messages tempered as N_eff = N / (1 + (N − 1) ρ) looks,
``mapping.semantics.factor_graph.appearance_tempering``); it does not move the segmentation either. With
``--appearance-correlation-length L`` (repeatable, needs ``--appearance-region-correlation``) one more per L: that
layer with ``semantics.appearance_correlation_length = L`` (the correlation decays as ρ exp(−d / L) with the nodes'
distance, ``mapping.semantics.appearance_decay``; the positions are the map's node poses, where the mapper gives its
layer the nodes' odometry positions: on these registered logs both are the given poses up to the map's corrections).

Per variant: semantic accuracy on room categories (mean over non-hallway true regions, the issue's figure) and
hallways, per true category, and the **region confusion**: for the nodes of each true category, the share whose
map region's most probable category is each category. ``hard``: the same accuracy with each region's distribution
replaced by its most probable category (what the cosine loses to the spread alone).

Writes ``OUT.{json,md}``.
"""

from __future__ import annotations

import argparse
import pickle
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from benchmarks.mapping.radish_common import (
    BUILDINGS,
    REGISTRATION_JSON,
    RESULTS,
    RealLog,
    load_log,
    require_data,
)
from benchmarks.mapping.radish_segmentation import DIGEST, bracket_map, transforms
from benchmarks.data import data_root
from benchmarks.provenance import write_results
from mapping.config import ParticleConfig, SemanticsConfig, SemmapConfig
from mapping.evaluation.map_metrics import evaluate_map
from mapping.evaluation.node_truth import truth_region_edges
from mapping.evaluation.plan_registration import plan_truth
from mapping.io.truth import Truth
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantic_map import SemanticMap
from mapping.semantics import FactorGraphSemantics, default_semantic_model
from mapping.semantics.builtin import semantic_layer_factory
from mapping.semantics.laser_data import SAME_BUILDING_MAPS
from mapping.semantics.laser_features import model_features
from mapping.semantics.model import SemanticModel
from mapping.semantics.region_extent import load_region_extent_cue, scan_extent
from mapping.semantics.scene_classifier import load_classifier
from mapping.simulation.floor_plan import FloorPlan
from mapping.simulation.generated_floor import generated_floor
from mapping.simulation.ipa_floor import ipa_floor

APPEARANCES = ("room", "hallway", "open_area")


def layered(doc: SemanticMap, assign: list[int], edges: set[tuple[int, int]], laser: list[dict[str, float]],
            cfg: SemanticsConfig | None, model: SemanticModel | None = None,
            extents: list[float] | None = None) -> SemanticMap:
    """:func:`bracket_map` with the layer of ``cfg`` (τ, outliers, ``region_extent_cue`` with the nodes' scan
    ``extents``; ``None``: the fresh layer's defaults) and ``model`` (``None``: the shipped semantic model)."""
    if cfg is None and model is None:
        return bracket_map(doc, assign, edges, laser)
    cfg = cfg or SemanticsConfig(appearance_correlation=0.0, appearance_outliers="category")
    layer = semantic_layer_factory(cfg, model)()  # every semantics.* option of cfg, as the mapper builds it
    assert isinstance(layer, FactorGraphSemantics)
    for k, (g, probs) in enumerate(zip(assign, laser, strict=True)):
        layer.observe_position(k, doc.nodes[k].pose[0], doc.nodes[k].pose[1])  # ignored without the length
        layer.add_node(k, g)
        layer.observe_builtin(k, "laser", probs)
        if extents is not None:
            layer.observe_extent(k, extents[k])
    data = bracket_map(doc, assign, edges, laser).model_dump()
    for r in data["regions"]:
        r["category"] = dict(zip(layer.categories, layer.category_distribution(r["id"]).tolist()))
    return SemanticMap.model_validate(data)


def hard(doc: SemanticMap) -> SemanticMap:
    """``doc`` with every region's category distribution replaced by its most probable category, one-hot."""
    data = doc.model_dump()
    for r in data["regions"]:
        top = max(r["category"], key=r["category"].get)
        r["category"] = {c: float(c == top) for c in r["category"]}
    return SemanticMap.model_validate(data)


def figures(doc: SemanticMap, truth: Truth, true_cats: list[str]) -> dict[str, object]:
    """Room-category / hallway accuracy, per category, of ``doc`` (soft and hard) and its region confusion."""
    out: dict[str, object] = {}
    for name, d in (("soft", doc), ("hard", hard(doc))):
        m = evaluate_map(d, truth)
        rooms = [r.semantic_accuracy for r in m.by_region if r.category != "hallway"]
        halls = [r.semantic_accuracy for r in m.by_region if r.category == "hallway"]
        out[name] = {"rooms": float(np.mean(rooms)), "hallways": float(np.mean(halls)) if halls else None,
                     "by_category": {c.category: c.semantic_accuracy for c in m.by_category}}
    top = {r.id: max(r.category, key=r.category.get) for r in doc.regions}
    conf: dict[str, Counter[str]] = defaultdict(Counter)
    for n, c in zip(doc.nodes, true_cats, strict=True):
        conf[c][top[n.region]] += 1
    out["confusion"] = {c: dict(v) for c, v in sorted(conf.items())}
    return out


def training_prior(data: Path, plan: str) -> dict[str, float]:
    """P(C) = room-category frequencies of the laser training floors (the ipa same-building maps but ``plan``,
    generated floors 100–105), add-one over the semantic model's categories: a what-if for the semantic model."""
    floors = [ipa_floor(n, data_dir=data) for n in SAME_BUILDING_MAPS if n != plan]
    floors += [generated_floor(seed=s) for s in range(100, 106)]
    counts = Counter(r.category for f in floors for r in f.rooms)
    cats = default_semantic_model().category_names
    total = sum(counts[c] + 1 for c in cats)
    return {c: (counts[c] + 1) / total for c in cats}


def with_prior(model: SemanticModel, prior: dict[str, float]) -> SemanticModel:
    """A validated copy of ``model`` with ``category_prior`` (``model_copy`` would keep its cached tables)."""
    return SemanticModel.model_validate({**model.model_dump(by_alias=True), "category_prior": prior})


def audit_seed(log: RealLog, floor: FloorPlan, truth: Truth, seed: int, args: argparse.Namespace,
               prior: dict[str, float]) -> dict[str, object]:
    """Every variant's figures for one seed's map of ``log``."""
    cfg = SemmapConfig(particles=ParticleConfig(count=args.particles, seed=seed),
                       semantics=SemanticsConfig(laser_classifier=str(args.laser_classifier[0])))
    cache = None if args.map_cache is None else args.map_cache / f"{log.name}_seed{seed}_p{args.particles}.pkl"
    if cache is not None and cache.is_file():
        doc, scans = pickle.loads(cache.read_bytes())
    else:
        mapper = SemanticGraphMapper(cfg).run(log.events)
        doc = semantic_map(mapper, input_digest=DIGEST)
        by_id = {n.id: n for n in mapper.nodes}
        scans = [by_id[n.id].scan for n in doc.nodes]
        if cache is not None:
            cache.parent.mkdir(parents=True, exist_ok=True)
            cache.write_bytes(pickle.dumps((doc, scans)))
    recs = [truth.at(n.t) for n in doc.nodes]
    true_cats = [r.category for r in recs]
    appearance = {f"R{k + 1}": room.appearance for k, room in enumerate(floor.rooms)}
    true_app = [appearance[r.region] for r in recs]
    assign = [n.region for n in doc.nodes]
    edges = {(int(a), int(b)) for a, b in doc.region_edges}
    ids = {g: k for k, g in enumerate(sorted({r.region for r in recs}))}
    perfect_edges = {(ids[a], ids[b]) for a, b in truth_region_edges(truth) if a in ids and b in ids}
    perfect_assign = [ids[r.region] for r in recs]

    sources: dict[str, list[dict[str, float]]] = {}
    per_scan: dict[str, dict[str, object]] = {}
    for path in args.laser_classifier:
        clf = load_classifier(path)
        probs = [clf.probs_dict(model_features(s.ranges, s.angles(), range_max=s.range_max,
                                               names=clf.feature_names)) for s in scans]
        sources[str(path)] = probs
        pred = [max(p, key=p.get) for p in probs]
        table: dict[str, Counter[str]] = defaultdict(Counter)
        for c, p in zip(true_cats, pred, strict=True):
            table[c][p] += 1
        per_scan[str(path)] = {"accuracy": float(np.mean([a == b for a, b in zip(pred, true_app)])),
                               "by_category": {c: dict(v) for c, v in sorted(table.items())}}
    sources["oracle"] = [{a: float(a == t) for a in APPEARANCES} for t in true_app]

    layers: tuple[tuple[str, SemanticsConfig | None, SemanticModel | None], ...] = (
        ("fresh layer", None, None), ("mapper's layer", cfg.semantics, None),
        ("mapper's layer + training-floor P(C)", cfg.semantics,
         with_prior(default_semantic_model(), prior)),
        ("mapper's layer + fitted P(C)", cfg.semantics, default_semantic_model().with_fitted_prior()))
    if args.region_extent_cue:  # semantics.region_extent_cue = builtin, alone and with the fitted prior
        with_cue = cfg.semantics.model_copy(update={"region_extent_cue": "builtin"})
        layers += (("mapper's layer + region extent cue", with_cue, None),
                   ("mapper's layer + fitted P(C) + region extent cue", with_cue,
                    default_semantic_model().with_fitted_prior()))
    if args.appearance_region_correlation is not None:  # semantics.appearance_region_correlation = RHO
        rho = args.appearance_region_correlation
        layers += ((f"mapper's layer + correlated appearance ρ {rho:g}",
                    cfg.semantics.model_copy(update={"appearance_region_correlation": rho}), None),)
        for length in args.appearance_correlation_length:  # semantics.appearance_correlation_length = L
            layers += ((f"mapper's layer + correlated appearance ρ {rho:g}, length {length:g} m",
                        cfg.semantics.model_copy(update={"appearance_region_correlation": rho,
                                                         "appearance_correlation_length": length}), None),)
    clip = load_region_extent_cue("builtin").clip
    extents = [scan_extent(s.ranges, s.angle_increment, s.range_min, clip) for s in scans]
    variants: dict[str, dict[str, object]] = {"mapper": figures(doc, truth, true_cats)}
    for name, probs in sources.items():
        for layer_name, layer_cfg, model in layers:
            variants[f"{name} | map segmentation, {layer_name}"] = figures(
                layered(doc, assign, edges, probs, layer_cfg, model, extents), truth, true_cats)
            variants[f"{name} | perfect segmentation, {layer_name}"] = figures(
                layered(doc, perfect_assign, perfect_edges, probs, layer_cfg, model, extents), truth, true_cats)
    return {"seed": seed, "nodes": len(doc.nodes), "map_regions": len(doc.regions),
            "true_appearance": {f"{c}/{a}": n for (c, a), n in Counter(zip(true_cats, true_app)).items()},
            "true_region_categories": dict(Counter(c for _, c in {(r.region, r.category) for r in recs})),
            "per_scan": per_scan, "variants": variants}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--log", default="freiburg-079", choices=list(BUILDINGS))
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--registration", type=Path, default=REGISTRATION_JSON)
    ap.add_argument("--laser-classifier", action="append", type=Path, required=True,
                    help="a laser model (repeatable; the first also drives the mapper)")
    ap.add_argument("--out", type=Path, default=RESULTS / "radish_room_audit")
    ap.add_argument("--region-extent-cue", action="store_true",
                    help="also the mapper's layer with semantics.region_extent_cue = builtin (alone, with fitted P(C))")
    ap.add_argument("--appearance-region-correlation", type=float, default=None, metavar="RHO",
                    help="also the mapper's layer with semantics.appearance_region_correlation = RHO")
    ap.add_argument("--appearance-correlation-length", type=float, action="append", default=[], metavar="L",
                    help="also the layer of --appearance-region-correlation with semantics.appearance_correlation_length"
                         " = L (repeatable)")
    ap.add_argument("--map-cache", type=Path, default=None,
                    help="folder of pickled maps: read when present, else written (re-scoring other models)")
    args = ap.parse_args()
    require_data()
    tr = transforms(args.registration)[args.log]
    log = load_log(args.log)
    floor = ipa_floor(log.plan, resolution=tr.resolution)
    truth = Truth(plan_truth(log.scans, floor, tr))
    prior = training_prior(data_root(), log.plan)
    seeds = [audit_seed(log, floor, truth, int(s), args, prior) for s in args.seeds.split(",")]
    result = {"log": args.log, "particles": args.particles, "training_prior": prior,
              "fitted_prior": default_semantic_model().fitted_category_prior, "seeds": seeds}
    write_results(args.out.with_suffix(".json"), result)
    write_results(args.out.with_suffix(".md"), report(result))
    print(report(result))


def report(r: dict) -> str:  # type: ignore[type-arg]
    pct = lambda v: "–" if v is None else f"{100 * v:.1f}"  # noqa: E731
    lines = [f"# Room categories on {r['log']}: the laser classifier's errors against the semantic model's spread", "",
             "Semantic accuracy without language, % (rooms = mean over non-hallway true regions, the issue's figure; "
             "soft = the map's category distributions, the reported figure; hard = each region's most probable "
             "category one-hot). `oracle` = the true appearance class of the node's plan room. Fresh layer = "
             "`radish_segmentation`'s independent-looks bracket (τ = 0); mapper's layer = τ 0.94, marginal outliers; training-floor "
             "P(C) = " + ", ".join(f"{c} {v:.2f}" for c, v in r["training_prior"].items()) + "; fitted P(C) "
             "(`semantics.category_prior = fitted`) = "
             + ", ".join(f"{c} {v:.2f}" for c, v in (r.get("fitted_prior") or {}).items()) + ".", ""]
    for sd in r["seeds"]:
        lines += [f"## Seed {sd['seed']}", "",
                  f"{sd['nodes']} nodes, {sd['map_regions']} map regions; true regions by category: "
                  + ", ".join(f"{c} {n}" for c, n in sorted(sd["true_region_categories"].items()))
                  + "; nodes by category / plan appearance: "
                  + ", ".join(f"{k} {n}" for k, n in sorted(sd["true_appearance"].items())) + ".", "",
                  "| model | per-scan accuracy | per-scan class by true category: room / hallway / open_area |",
                  "|---|---|---|"]
        for name, s in sd["per_scan"].items():
            cells = "; ".join(f"{c} {v.get('room', 0)} / {v.get('hallway', 0)} / {v.get('open_area', 0)}"
                              for c, v in s["by_category"].items())
            lines.append(f"| `{Path(name).name}` | {pct(s['accuracy'])} | {cells} |")
        cats = sorted({c for v in sd["variants"].values() for c in v["soft"]["by_category"]})
        lines += ["", "| laser output | segmentation, layer | rooms soft | rooms hard | hallways soft | "
                  + " | ".join(f"{c} soft" for c in cats) + " |", "|---|---|---|---|---|" + "---|" * len(cats)]
        for name, v in sd["variants"].items():
            src, _, seg = name.partition(" | ")
            a, h = v["soft"], v["hard"]
            lines.append(f"| `{Path(src).name}` | {seg or 'the mapper itself'} | {pct(a['rooms'])} "
                         f"| {pct(h['rooms'])} | {pct(a['hallways'])} | "
                         + " | ".join(pct(a["by_category"].get(c)) for c in cats) + " |")
        lines += ["", "Region confusion (nodes of each true category by their region's most probable category):", ""]
        for name, v in sd["variants"].items():
            src, _, seg = name.partition(" | ")
            lines.append(f"- `{Path(src).name}`, {seg or 'the mapper itself'}: " + "; ".join(
                f"**{c}** → " + ", ".join(f"{k} {n}" for k, n in sorted(t.items(), key=lambda x: -x[1]))
                for c, t in v["confusion"].items()))
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
