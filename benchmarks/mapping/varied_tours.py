"""Varied tours (issue 19 item 1): named sensor, motion and plan variants × ipa buildings × seeds.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.varied_tours [--quick] [--variants baseline,fov360]
        [--buildings A,B] [--seeds 0-2] [--language-seeds 0-2] [--narrators dense,third] [--particles 10]
        [--workers 2] [--out PATH] [--cache ROWS.jsonl] [--covisibility V1,V2] [--note TEXT]
        [--set SECTION.FIELD=VALUE ...]

Every (variant, building, seed) is one simulated tour (``mapping.simulation``; the variant's ``SimulationConfig``
fields, ``furniture`` the building's ``NAME_furnitures.png`` for the laser and the planner, rooms from the plain
plan), mapped by ``SemanticGraphMapper`` with the defaults (``particles``, particle seed = tour seed) with
language off and, at the ``--language-seeds`` (default: every seed; a language run costs several times the other),
once per narrator with it on. The tour is simulated with the guide speaking at every narration moment
(``narration_per_room = 1``); each narrator of ``--narrators`` (``benchmarks.language.narrators.NARRATORS``:
``dense`` keeps every utterance, ``third`` one per three visited rooms in number (drawn from every moment,
hallways included), ``quarter`` one per four, ``third_visited`` one per three visited rooms said in them,
``dense_every_room`` ``dense`` with one egocentric line more in every entered room no line names; timing and
phrasing variants too) rewrites its utterances before mapping, so every narrator's run has the same sensor data
and the same run without language. Appearance comes from the shipped classifiers on what the robot senses (the
tour carries no simulated appearance events, ``appearance_rate_hz = 0``), so a changed laser reaches the semantics
too. Scores
(``mapping.evaluation.map_metrics.evaluate_map``, the paper's §V): segmentation Jaccard, S_c ÷ the ground-truth
segmentation's S_c, topological error, semantic accuracy with and without language, and the language gain of
``benchmarks.language.narrators.tour_gain`` (mean over the tour's categories of with − without, points), per
narrator; and per narrator the Fig. 8 count (``fig8_<narrator>``, ``benchmarks.language.fig8``, the grounding
benchmark's definition: allocentric map-frame utterances with never-labelled landmarks whose referent's region has
the named label first, of mapped referents, with its misses by cause; ``all_allocentric`` the same over every
allocentric utterance). The segmentation figures are those of the first narrator's map when the tour has language runs.

Reported per variant: the mean, the mean of every seed, every building's mean and the worst building, and the
paired difference to ``baseline`` (same building and seed); per variant and narrator the language gain, its
worst tour and the count of tours it made worse; and issue 19's "done when" targets over every tour of the run
(:data:`TARGETS`: the mean, every seed, the worst building and whether it is met).

Nothing is fitted here, and the default buildings are held out of everything the defaults were fitted on: the
shipped laser and camera classifiers' training buildings (``docs/models/``), the ipa floors of
``benchmarks.mapping.quality`` and the doorway-evidence fit set (``benchmarks/results/room_segmentation_fit.md``);
each building's figure is therefore a leave-one-building-out figure as it stands.

``--quick``: 3 buildings (lab_b_scan, office_b, office_f) × seeds 0-2 × every variant. Writes
``benchmarks/results/varied_tours.{json,md}`` (``--out`` elsewhere; ``--quick`` writes ``varied_tours_quick``).
``--covisibility V1,V2`` adds, for those variants per building (first seed), the share of node pairs (a node per
metre of true travel, pairs ≤ 15 m apart) that the default similarity (``mapping.filter.covisibility``, at true
poses) calls co-visible, within one true room and across two: what the segmentation's cuts are made of.
``--note TEXT`` is printed under the title. Tours run variant by variant in ``--variants`` order. ``--cache``: every
finished tour is appended there as a JSON line and reused by a later run (same job and particles, every
narrator asked for and the same ``--set`` overrides), so an interrupted run resumes; not keyed by the code (empty it
after changing the mapper). ``--set SECTION.FIELD=VALUE`` (``benchmarks.cli.config_overrides``; needs ``--out``)
changes the mapper's configuration in every run of a tour, with and without language.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.cli import int_ranges, overrides_needing_out
from benchmarks.language.fig8 import clause_lines, fig8_lines, tour_fig8, tour_labels, truth_room_of
from benchmarks.language.narrators import NARRATORS, narrate_variant, tour_gain
from benchmarks.provenance import RESULTS, write_results
from mapping.config import ParticleConfig, SemmapConfig, SimulationConfig
from mapping.events import UtteranceEvent
from mapping.evaluation.map_metrics import MapMetrics, evaluate_map
from mapping.filter.covisibility import NodeView, covisibility
from mapping.geometry import relative_xy
from mapping.io.truth import Truth
from mapping.map_export import semantic_map
from mapping.odometry_delay import with_estimated_delay
from mapping.semantic_graph import SemanticGraphMapper
from mapping.simulation.ipa_floor import ipa_floor
from mapping.simulation.simulator import simulate_tour

DIGEST = "sha256:" + "0" * 64
#: Variant → SimulationConfig fields (``furniture``: read the furniture plan). ``baseline`` is the simulator's
#: defaults: 181 beams over 180° (so it is also the 180° field of view), 1 cm range noise, 1 % dropouts, 5 Hz.
VARIANTS: dict[str, dict[str, Any]] = {
    "baseline": {},
    "fov270": {"fov_deg": 270.0, "beams": 271},
    "fov360": {"fov_deg": 360.0, "beams": 361},
    "noisy": {"range_noise_std": 0.03, "dropout_rate": 0.05},
    "slow_scans": {"scan_rate_hz": 2.0},
    "odom_bias": {"odom_scale_bias": 0.03, "odom_turn_bias": 0.03, "odom_curvature_bias": 0.005},
    "stops": {"pause_per_m": 0.05, "pause_s": 8.0},
    "fast": {"speed": 1.4},
    "furniture": {"furniture": True},
}
#: Held out of every fit (see the module docstring); --quick uses the first three.
BUILDINGS = ["lab_b_scan", "office_b", "office_f", "lab_f_scan", "office_c", "office_g"]
METRICS = ("jaccard", "S_c_ratio", "topological_error", "semantic_no_language", "semantic_language", "language_gain")
#: Narrators mapped by default (``benchmarks.language.narrators.NARRATORS``): the two densities issue 19 targets.
DEFAULT_NARRATORS = ("dense", "third")
#: Issue 19's "done when" figures on the test bed: (name, row key, kind, threshold). ``min``: the mean must reach
#: the threshold; ``max``: must not exceed it; ``worst_min`` / ``worst_max``: the worst building's mean likewise;
#: ``no_negative``: no tour below zero (over every narrator).
TARGETS: tuple[tuple[str, str, str, float], ...] = (
    ("segmentation Jaccard, mean", "jaccard", "min", 0.75),
    ("segmentation Jaccard, worst building", "jaccard", "worst_min", 0.55),
    ("topological error, mean", "topological_error", "max", 0.02),
    ("topological error, worst building", "topological_error", "worst_max", 0.05),
    ("S_c / perfect segmentation's S_c, mean", "S_c_ratio", "min", 0.9),
    ("language gain >= 0 on every tour (negative tours)", "language_gain_*", "no_negative", 0.0),
    ("language gain at dense narration, mean (pts)", "language_gain_dense", "min", 15.0),
    ("language gain at one utterance per three rooms, mean (pts)", "language_gain_third", "min", 5.0),
    # The same target read with the narrator that places its lines in the rooms it visits (``third`` draws them
    # from every narration moment, hallways and rooms never entered included); met is None when it was not run.
    ("language gain at one utterance per three visited rooms said in them, mean (pts)", "language_gain_third_visited",
     "min", 5.0),
    ("semantic accuracy with dense narration, mean", "semantic_language_dense", "min", 0.85),
    # The same two dense targets read with the narrator that names every room the robot enters (``dense`` leaves a
    # room unnamed when its stop line is allocentric about another room or when no stop is made in it).
    ("language gain at dense narration, every room entered named, mean (pts)", "language_gain_dense_every_room",
     "min", 15.0),
    ("semantic accuracy with dense narration, every room entered named, mean", "semantic_language_dense_every_room",
     "min", 0.85),
)


def lower_is_worse(metric: str) -> bool:
    """Whether lower is worse for ``metric`` (the worst building is the min), else higher is (topological error)."""
    return metric != "topological_error"


def metrics_of(rows: list[dict[str, Any]]) -> list[str]:
    """:data:`METRICS` and the per-narrator language metrics the rows carry, in first-seen order."""
    extra = [k for r in rows for k in r.get("narrator_metrics", [])]
    return [*METRICS, *dict.fromkeys(extra)]


def variant_tour(variant: str, building: str, seed: int):  # type: ignore[no-untyped-def]
    """The simulated tour of one job (the guide speaking at every narration moment)."""
    fields = dict(VARIANTS[variant])
    furniture = bool(fields.pop("furniture", False))
    cfg = SimulationConfig(appearance_rate_hz=0.0, narration_per_room=1.0, **fields)
    return simulate_tour(ipa_floor(building, furniture=furniture), config=cfg, rng=np.random.default_rng(seed))


def narration_lines(tour, building: str, seed: int, narrator: str) -> list[tuple[float, str, dict]]:  # type: ignore[no-untyped-def,type-arg]
    """``narrator``'s (time, text, narration-truth record) on ``tour`` (seeded by seed, building and narrator, as
    ``benchmarks.language.narrators`` does)."""
    rng = np.random.default_rng([seed, sum(map(ord, building)), sum(map(ord, narrator))])
    return narrate_variant(tour, NARRATORS[narrator], rng)


def narrated_events(tour, building: str, seed: int, narrator: str) -> list:  # type: ignore[no-untyped-def,type-arg]
    """``tour``'s events with its utterances replaced by ``narrator``'s (:func:`narration_lines`)."""
    said = [UtteranceEvent(t=t, text=text) for t, text, _ in narration_lines(tour, building, seed, narrator)]
    events = [e for e in tour.events if e.type != "utterance"] + said
    order = {"odometry": 0, "scan": 1, "image": 2, "appearance": 3, "utterance": 4}
    return sorted(events, key=lambda e: (e.t, order[e.type]))


def _map(events: list, seed: int, particles: int, language: bool,  # type: ignore[type-arg]
         overrides: dict[str, object] | None = None) -> tuple[SemanticGraphMapper, float]:
    cfg = SemmapConfig(particles=ParticleConfig(count=particles, seed=seed)).with_overrides(dict(overrides or {}))
    cfg = cfg.model_copy(update={"language": cfg.language.model_copy(update={"enabled": language})})
    t0 = time.perf_counter()
    cfg = with_estimated_delay(cfg, events)  # nodes.odometry_delay_auto: the whole tour first, as map_path
    mapper = SemanticGraphMapper(cfg).run(events)
    return mapper, time.perf_counter() - t0


def _by_category(m: MapMetrics) -> dict[str, float]:
    return {c.category: c.semantic_accuracy for c in m.by_category}


def run_one(job: tuple[Any, ...]) -> dict[str, Any]:
    """Simulate, map without and (``job[4]``) with language once per narrator (``job[5]``, default
    :data:`DEFAULT_NARRATORS`), with the configuration overrides ``job[6]`` (default none), score. Segmentation figures are the first narrator's run when there is one (the map
    of the narrated tour), else the run without's (``jaccard_no_language`` is always the run without); language
    fields are None without language runs. ``semantic_language`` / ``language_gain`` are the first narrator's;
    ``semantic_language_<narrator>`` / ``language_gain_<narrator>`` / ``utterances_<narrator>`` every narrator's.
    ``job[6]``, when given, is the configuration overrides of every run (``--set``)."""
    variant, building, seed, particles, with_language = job[:5]
    narrators = tuple(job[5]) if len(job) > 5 else DEFAULT_NARRATORS
    overrides: dict[str, object] = dict(job[6]) if len(job) > 6 else {}
    tour = variant_tour(variant, building, seed)
    truth = Truth(tour.truth)
    mapper, secs = _map(tour.events, seed, particles, False, overrides)
    m0 = evaluate_map(semantic_map(mapper, input_digest=DIGEST), truth)
    runs: dict[str, MapMetrics] = {}
    said: dict[str, int] = {}
    fig8: dict[str, dict[str, Any]] = {}
    for name in narrators if with_language else ():
        events = narrated_events(tour, building, seed, name)
        said[name] = sum(e.type == "utterance" for e in events)
        mapper, dt = _map(events, seed, particles, True, overrides)
        secs += dt
        runs[name] = evaluate_map(semantic_map(mapper, input_digest=DIGEST), truth)
        fig8[name] = tour_fig8(mapper, [u[2] for u in narration_lines(tour, building, seed, name)], truth,
                               tour_labels(tour), room_of=truth_room_of(tour))
    ml = runs[narrators[0]] if runs else None
    m = ml or m0
    lang = {q.region: q.semantic_accuracy for q in ml.by_region} if ml else {}
    no_lang = {q.region: q.semantic_accuracy for q in m0.by_region}
    per_narrator: dict[str, Any] = {}
    for name, mn in runs.items():
        per_narrator[f"semantic_language_{name}"] = mn.semantic_accuracy
        per_narrator[f"language_gain_{name}"] = tour_gain(_by_category(mn), _by_category(m0))
        per_narrator[f"jaccard_{name}"] = mn.segmentation_accuracy
        per_narrator[f"utterances_{name}"] = said[name]
        per_narrator[f"fig8_{name}"] = fig8[name]
    return {
        "variant": variant, "building": building, "seed": seed, "particles": particles, "language": with_language,
        "narrators": list(narrators) if with_language else [], "overrides": overrides,
        "narrator_metrics": [k for name in runs for k in (f"semantic_language_{name}", f"language_gain_{name}")],
        "length_m": round(tour.length, 1), "nodes": m.nodes, "true_rooms": m.true_regions, "regions": m.map_regions,
        "utterances": said.get(narrators[0], sum(e.type == "utterance" for e in tour.events)),
        "jaccard": m.segmentation_accuracy, "S_c": m.topology.compactness, "ceiling_S_c": m.ceiling.compactness,
        "S_c_ratio": m.topology.compactness / max(m.ceiling.compactness, 1e-9),
        "topological_error": m.topology.topological_error,
        "semantic_language": ml.semantic_accuracy if ml else None,
        "semantic_no_language": m0.semantic_accuracy,
        "language_gain": tour_gain(_by_category(ml), _by_category(m0)) if ml else None,
        "jaccard_no_language": m0.segmentation_accuracy,
        "by_room": [{"room": r.region, "category": r.category, "nodes": r.nodes, "jaccard": round(r.segmentation_accuracy, 3),
                     "semantic_no_language": round(no_lang[r.region], 3),
                     "semantic_language": round(lang[r.region], 3) if r.region in lang else None}
                    for r in m.by_region],
        "by_category": {c: {"language": _by_category(ml).get(c) if ml else None, "no_language": v,
                            **{name: _by_category(mn).get(c) for name, mn in runs.items()}}
                        for c, v in _by_category(m0).items()},
        **per_narrator,
        "seconds": round(secs, 1),
    }


def covisibility_shares(job: tuple[str, str, int]) -> dict[str, Any]:
    """Share of same-room and of cross-room node pairs the default co-visibility test joins, at true poses."""
    variant, building, seed = job
    tour = variant_tour(variant, building, seed)
    cfg = SemmapConfig()
    scans = [e for e in tour.events if e.type == "scan"]
    poses = tour.trajectory.at([e.t for e in scans])
    region = [r.region for r in tour.truth]
    nodes: list[int] = []
    for k, p in enumerate(poses):
        if not nodes or math.hypot(*(p[:2] - poses[nodes[-1]][:2])) >= cfg.nodes.spacing:
            nodes.append(k)
    bis = cfg.regions
    views = [NodeView(scans[k], open_range=bis.visibility_open_range) for k in nodes]
    counts = {"same": [0, 0], "cross": [0, 0]}
    for a in range(len(nodes)):
        for b in range(a + 1, len(nodes)):
            pa, pb = poses[nodes[a]], poses[nodes[b]]
            if math.hypot(*(pa[:2] - pb[:2])) > 15.0:
                continue
            v = covisibility(views[a], pa, views[b], pb, margin=bis.visibility_margin, min_aperture=bis.visibility_aperture)
            c = counts["same" if region[nodes[a]] == region[nodes[b]] else "cross"]
            c[0] += int(v > 0)
            c[1] += 1
    return {"variant": variant, "building": building, "seed": seed, "nodes": len(nodes),
            "same_room": counts["same"][0] / max(counts["same"][1], 1), "same_pairs": counts["same"][1],
            "cross_room": counts["cross"][0] / max(counts["cross"][1], 1), "cross_pairs": counts["cross"][1]}


def summarise(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per variant and metric: mean, per-seed means, per-building means, worst building, paired Δ to baseline."""
    base = {(r["building"], r["seed"]): r for r in rows if r["variant"] == "baseline"}
    out: dict[str, dict[str, Any]] = {}
    for variant in dict.fromkeys(r["variant"] for r in rows):
        mine = [r for r in rows if r["variant"] == variant]
        entry: dict[str, Any] = {"tours": len(mine)}
        for metric in metrics_of(rows):
            scored = [r for r in mine if r.get(metric) is not None]
            if not scored:
                entry[metric] = None
                continue
            by_seed: dict[int, list[float]] = defaultdict(list)
            by_building: dict[str, list[float]] = defaultdict(list)
            for r in scored:
                by_seed[r["seed"]].append(r[metric])
                by_building[r["building"]].append(r[metric])
            bmeans = {b: float(np.mean(v)) for b, v in by_building.items()}
            pick = min if lower_is_worse(metric) else max
            worst = pick(bmeans, key=lambda b: bmeans[b])
            paired = [r[metric] - base[(r["building"], r["seed"])][metric] for r in scored
                      if base.get((r["building"], r["seed"]), {}).get(metric) is not None]
            negative = sorted(f"{r['building']}/{r['seed']}" for r in scored if r[metric] < 0)
            entry[metric] = {
                "tours": len(scored),
                "mean": float(np.mean([r[metric] for r in scored])),
                "per_seed": {str(s): float(np.mean(v)) for s, v in sorted(by_seed.items())},
                "per_building": bmeans,
                "worst_building": {"building": worst, "value": bmeans[worst]},
                "worst_tour": pick(({"building": r["building"], "seed": r["seed"], "value": r[metric]} for r in scored),
                                   key=lambda x: x["value"]),
                "delta_vs_baseline": float(np.mean(paired)) if paired else None,
                "negative_tours": negative,
            }
        out[variant] = entry
    return out


def targets(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Issue 19's :data:`TARGETS` over every tour of ``rows`` (all variants pooled): per target the mean (for
    ``no_negative`` the count of tours below zero), every seed's, every building's, the worst building, the worst
    tour and ``met`` (None when no tour carries the figure)."""
    out: list[dict[str, Any]] = []
    for name, key, kind, threshold in TARGETS:
        keys = ([k for k in metrics_of(rows) if k.startswith("language_gain_")] if key.endswith("*") else [key])
        vals = [(r["building"], r["seed"], r[k], k) for r in rows for k in keys if r.get(k) is not None]
        entry: dict[str, Any] = {"target": name, "key": key, "kind": kind, "threshold": threshold, "tours": len(vals)}
        if not vals:
            out.append(entry | {"met": None})
            continue
        by_seed: dict[int, list[float]] = defaultdict(list)
        by_building: dict[str, list[float]] = defaultdict(list)
        for b, s, v, _ in vals:
            by_seed[s].append(v)
            by_building[b].append(v)
        higher_worse = kind in ("max", "worst_max")
        if kind == "no_negative":
            worst_b = min(by_building, key=lambda b: min(by_building[b]))
            neg = sorted(f"{b}/{s} ({k.removeprefix('language_gain_')} {v:+.1f})" for b, s, v, k in vals if v < 0)
            wt = min(vals, key=lambda x: x[2])
            out.append(entry | {
                "mean": float(len(neg)),
                "per_seed": {str(s): float(sum(x < 0 for x in v)) for s, v in sorted(by_seed.items())},
                "per_building": {b: float(sum(x < 0 for x in v)) for b, v in by_building.items()},
                "worst_building": {"building": worst_b, "value": float(min(by_building[worst_b]))},
                "worst_tour": {"building": wt[0], "seed": wt[1], "value": float(wt[2]), "metric": wt[3]},
                "negative_tours": neg, "met": not neg})
            continue
        bmeans = {b: float(np.mean(v)) for b, v in by_building.items()}
        worst_b = (max if higher_worse else min)(bmeans, key=lambda b: bmeans[b])
        wt = (max if higher_worse else min)(vals, key=lambda x: x[2])
        mean = float(np.mean([v for _, _, v, _ in vals]))
        value = bmeans[worst_b] if kind.startswith("worst") else mean
        met = value <= threshold if higher_worse else value >= threshold
        out.append(entry | {
            "mean": mean, "per_seed": {str(s): float(np.mean(v)) for s, v in sorted(by_seed.items())},
            "per_building": bmeans, "worst_building": {"building": worst_b, "value": bmeans[worst_b]},
            "worst_tour": {"building": wt[0], "seed": wt[1], "value": float(wt[2])}, "met": bool(met)})
    return out


def _pct(x: float) -> str:
    return f"{100 * x:.1f}"


def target_lines(result: list[dict[str, Any]]) -> list[str]:
    """The markdown table of :func:`targets`."""
    lines = ["## Issue 19 targets (every tour of this run, all variants pooled)", "",
             "| target | threshold | tours | mean | per seed | worst building | worst tour | met |",
             "|---|---|---|---|---|---|---|---|"]
    for t in result:
        gain = "gain" in t["key"]
        pct = not gain and t["kind"] != "no_negative" and "S_c" not in t["key"]

        def f(x: float) -> str:
            return f"{100 * x:.1f} %" if pct else f"{x:+.1f}" if gain else f"{x:.2f}"
        op = {"min": "≥", "worst_min": "≥", "max": "≤", "worst_max": "≤", "no_negative": "="}[t["kind"]]
        thr = "0 tours < 0" if t["kind"] == "no_negative" else f"{op} {f(t['threshold'])}"
        if t["met"] is None:
            lines.append(f"| {t['target']} | {thr} | 0 | – | – | – | – | not run |")
            continue
        wb, wt = t["worst_building"], t["worst_tour"]
        if t["kind"] == "no_negative":
            mean = f"{int(t['mean'])} negative" + (f": {', '.join(t['negative_tours'])}" if t["negative_tours"] else "")
            seeds = ", ".join(f"{k}: {int(v)}" for k, v in t["per_seed"].items())
            worst = f"{wb['building']} (lowest tour {wb['value']:+.1f})"
            tour = f"{wt['value']:+.1f} ({wt['building']}/{wt['seed']}, {wt['metric'].removeprefix('language_gain_')})"
        else:
            mean = f(t["mean"])
            seeds = ", ".join(f"{k}: {f(v)}" for k, v in t["per_seed"].items())
            worst = f"{wb['building']} {f(wb['value'])}"
            tour = f"{f(wt['value'])} ({wt['building']}/{wt['seed']})"
        lines.append(f"| {t['target']} | {thr} | {t['tours']} | {mean} | {seeds} | {worst} | {tour} "
                     f"| {'yes' if t['met'] else '**no**'} |")
    return lines


def report(rows: list[dict[str, Any]], summary: dict[str, dict[str, Any]], particles: int, *, note: str = "",
           covis: list[dict[str, Any]] | None = None, narrators: tuple[str, ...] = ()) -> str:
    lines = [
        f"# Varied tours: sensor, motion and plan variants ({particles} particles)", "",
        *([note, ""] if note else []),
        "Nothing is fitted in this benchmark, and the buildings are held out of every fit of the defaults (shipped "
        "classifiers' training buildings, `benchmarks.mapping.quality`'s ipa floors, the doorway-evidence fit set): "
        "each building's figure is a leave-one-building-out figure as it stands. Appearance: the shipped laser "
        "classifier on the simulated scans (no simulated appearance events). Narration: the guide speaks at every "
        "narration moment (`narration_per_room = 1`), and each narrator of `benchmarks.language.narrators` rewrites "
        "those utterances (`dense` keeps them all, `third` one per three visited rooms).", "",
        f"Language: {sum(r['language'] for r in rows)} of {len(rows)} tours also mapped with language (seeds "
        f"{', '.join(str(x) for x in sorted({r['seed'] for r in rows if r['language']})) or 'none'}; narrators "
        f"{', '.join(narrators) or 'none'}); the language columns average those, and there the segmentation columns "
        f"are the map of the first narrator's run ({narrators[0] if narrators else '–'}).", "",
        "Variants: " + "; ".join(f"`{k}` {v or 'simulator defaults (180°, 181 beams)'}" for k, v in VARIANTS.items()
                                 if k in summary) + ".", "",
        *target_lines(targets(rows)), "",
        "## Per variant: mean over tours (worst building's mean over its seeds)", "",
        "| variant | tours | Jaccard % | S_c / ceiling | topo err % | semantic % no lang | semantic % lang "
        "| language gain (pts) | worst tour gain | Δ Jaccard vs baseline (pts) | Δ semantic no lang (pts) "
        "| Δ semantic lang (pts) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for v, s in summary.items():
        def cell(m: str, scale: float = 100.0, fmt: str = ".1f") -> str:
            if s[m] is None:
                return "–"
            w = s[m]["worst_building"]
            return f"{scale * s[m]['mean']:{fmt}} ({w['building']} {scale * w['value']:{fmt}})"

        def delta(m: str) -> str:
            d = s[m]["delta_vs_baseline"] if s[m] is not None else None
            return "–" if d is None else f"{100 * d:+.1f}"
        wt = s["language_gain"]["worst_tour"] if s["language_gain"] else None
        worst_gain = "–" if wt is None else f"{wt['value']:+.1f} ({wt['building']}/{wt['seed']})"
        lines.append(
            f"| {v} | {s['tours']} | {cell('jaccard')} | {cell('S_c_ratio', 1.0, '.2f')} | {cell('topological_error')} "
            f"| {cell('semantic_no_language')} | {cell('semantic_language')} | {cell('language_gain', 1.0)} "
            f"| {worst_gain} "
            f"| {delta('jaccard')} | {delta('semantic_no_language')} | {delta('semantic_language')} |")
    if narrators:
        lines += ["", "## Language per narrator: mean over tours (worst building), worst tour, tours made worse", "",
                  "| variant | narrator | tours | utterances / tour | semantic % lang | language gain (pts) "
                  "| worst tour gain | tours with gain < 0 |", "|---|---|---|---|---|---|---|---|"]
        for v, s in summary.items():
            for n in narrators:
                g, a = s.get(f"language_gain_{n}"), s.get(f"semantic_language_{n}")
                if g is None or a is None:
                    continue
                said = [r[f"utterances_{n}"] for r in rows if r["variant"] == v and r.get(f"utterances_{n}") is not None]
                wb, wa, wt = g["worst_building"], a["worst_building"], g["worst_tour"]
                lines.append(
                    f"| {v} | {n} | {g['tours']} | {np.mean(said):.1f} | {_pct(a['mean'])} ({wa['building']} "
                    f"{_pct(wa['value'])}) | {g['mean']:+.1f} ({wb['building']} {wb['value']:+.1f}) "
                    f"| {wt['value']:+.1f} ({wt['building']}/{wt['seed']}) "
                    f"| {len(g['negative_tours'])}{' (' + ', '.join(g['negative_tours']) + ')' if g['negative_tours'] else ''} |")
    seeds = list(next(iter(summary.values()))["jaccard"]["per_seed"])
    lines += ["", "## Per seed (mean over buildings): Jaccard % / topo err % / semantic % without / with language", "",
              "| variant | " + " | ".join(f"seed {k}" for k in seeds) + " |", "|---|" + "---|" * len(seeds)]
    for v, s in summary.items():
        def seed_cell(k: str) -> str:
            lang = s["semantic_language"]["per_seed"].get(k) if s["semantic_language"] else None
            return (f"{_pct(s['jaccard']['per_seed'][k])} / {_pct(s['topological_error']['per_seed'][k])} / "
                    f"{_pct(s['semantic_no_language']['per_seed'][k])} / {'–' if lang is None else _pct(lang)}")
        lines.append(f"| {v} | " + " | ".join(seed_cell(k) for k in seeds if k in s["jaccard"]["per_seed"]) + " |")
    buildings = list(dict.fromkeys(r["building"] for r in rows))
    lines += ["", "## Per building (mean over seeds): Jaccard % / S_c ÷ ceiling / topo err % / semantic % without / "
              "with language", "", "| variant | " + " | ".join(buildings) + " |", "|---|" + "---|" * len(buildings)]
    for v, s in summary.items():
        cells = []
        for b in buildings:
            pb = {m: s[m]["per_building"].get(b) if s[m] else None for m in METRICS}
            lang = "–" if pb["semantic_language"] is None else _pct(pb["semantic_language"])
            cells.append("" if pb["jaccard"] is None else
                         f"{_pct(pb['jaccard'])} / {pb['S_c_ratio']:.2f} / {_pct(pb['topological_error'])} / "
                         f"{_pct(pb['semantic_no_language'])} / {lang}")
        lines.append(f"| {v} | " + " | ".join(cells) + " |")
    if covis:
        lines += ["", "## Co-visibility at true poses (default similarity): share of node pairs joined", "",
                  "| variant | building | seed | nodes | same room | across rooms |", "|---|---|---|---|---|---|"]
        lines += [f"| {c['variant']} | {c['building']} | {c['seed']} | {c['nodes']} | {c['same_room']:.2f} "
                  f"({c['same_pairs']} pairs) | {c['cross_room']:.3f} ({c['cross_pairs']} pairs) |" for c in covis]
    lines += ["", "## Every tour", "",
              "| variant | building | seed | m | nodes | rooms | regions | utt. | Jaccard % | S_c / ceil | topo err % "
              "| sem. % no lang | sem. % lang | gain (pts) | per narrator: utt. / sem. % / gain | s |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        per = "; ".join(f"{n} {r[f'utterances_{n}']} / {_pct(r[f'semantic_language_{n}'])} / "
                        f"{r[f'language_gain_{n}']:+.1f}" for n in r.get("narrators", [])
                        if r.get(f"language_gain_{n}") is not None) or "–"
        lines.append(
            f"| {r['variant']} | {r['building']} | {r['seed']} | {r['length_m']} | {r['nodes']} | {r['true_rooms']} "
            f"| {r['regions']} | {r['utterances']} | {_pct(r['jaccard'])} | {r['S_c_ratio']:.2f} "
            f"| {_pct(r['topological_error'])} | {_pct(r['semantic_no_language'])} "
            f"| {'–' if r['semantic_language'] is None else _pct(r['semantic_language'])} "
            f"| {'–' if r['language_gain'] is None else format(r['language_gain'], '+.1f')} | {per} | {r['seconds']} |")
    lines += fig8_lines(rows, narrators)
    for n in narrators:
        lines += clause_lines(rows, n)
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="3 buildings x seeds 0-2 x every variant")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--buildings", default=None, help=f"ipa plans (default {','.join(BUILDINGS)})")
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--language-seeds", default=None, help="seeds also mapped with language (default: every seed)")
    ap.add_argument("--narrators", default=",".join(DEFAULT_NARRATORS),
                    help=f"narrators of the language runs, the first one's map gives the segmentation figures "
                         f"(one of {', '.join(NARRATORS)})")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--cache", type=Path, default=None, help="JSON lines of finished tours, reused and appended")
    ap.add_argument("--covisibility", default="", metavar="V1,V2", help="co-visibility shares of these variants")
    ap.add_argument("--note", default="", help="text printed under the title")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="configuration override of every mapping run (needs --out)")
    args = ap.parse_args()
    overrides = overrides_needing_out(args.set, out_given=args.out is not None)
    variants = args.variants.split(",")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise SystemExit(f"--variants: unknown {', '.join(unknown)}; one of {', '.join(VARIANTS)}")
    narrators = tuple(args.narrators.split(","))
    if any(n not in NARRATORS for n in narrators):
        raise SystemExit(f"--narrators: one of {', '.join(NARRATORS)}")
    buildings = args.buildings.split(",") if args.buildings else BUILDINGS[:3] if args.quick else BUILDINGS
    out = args.out or RESULTS / ("varied_tours_quick" if args.quick else "varied_tours")
    seeds = int_ranges(args.seeds)
    lang_seeds = set(seeds if args.language_seeds is None else int_ranges(args.language_seeds))
    # Variant by variant (in --variants order), so a run stopped early has whole variants done.
    jobs = [(v, b, s, args.particles, s in lang_seeds, narrators, overrides)
            for v in variants for b in buildings for s in seeds]
    done: dict[tuple[Any, ...], dict[str, Any]] = {}
    if args.cache and args.cache.exists():
        for line in args.cache.read_text().splitlines():
            r = json.loads(line)
            r.setdefault("language", True)
            r.setdefault("narrators", [])
            if r.get("overrides", {}) != overrides:
                continue
            done[(r["variant"], r["building"], r["seed"], r["particles"])] = r
    # A cached tour serves a job if it has the language runs (every narrator) the job asks for.
    todo = [j for j in jobs if j[:4] not in done
            or (j[4] and not (done[j[:4]]["language"] and set(narrators) <= set(done[j[:4]]["narrators"])))]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for row in pool.map(run_one, todo):
            print(f"{row['variant']:10s} {row['building']:16s} seed {row['seed']} J {_pct(row['jaccard'])} "
                  f"topo {_pct(row['topological_error'])} sem {_pct(row['semantic_no_language'])}"
                  f"->{'–' if row['semantic_language'] is None else _pct(row['semantic_language'])} ({row['seconds']} s)",
                  flush=True)
            done[(row["variant"], row["building"], row["seed"], row["particles"])] = row
            if args.cache:
                with args.cache.open("a") as fh:
                    fh.write(json.dumps(row) + "\n")
    rows = sorted((done[j[:4]] for j in jobs), key=lambda r: (variants.index(r["variant"]), buildings.index(r["building"]),
                                                          r["seed"]))
    summary = summarise(rows)
    covis: list[dict[str, Any]] = []
    if args.covisibility:
        cv = args.covisibility.split(",")
        if any(v not in VARIANTS for v in cv):
            raise SystemExit(f"--covisibility: one of {', '.join(VARIANTS)}")
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            covis = list(pool.map(covisibility_shares, [(v, b, seeds[0]) for v in cv for b in buildings]))
    out.parent.mkdir(parents=True, exist_ok=True)
    write_results(out.with_suffix(".json"), {"variants": {v: VARIANTS[v] for v in variants}, "buildings": buildings,
                                             "narrators": list(narrators), "targets": targets(rows),
                                             "summary": summary, "covisibility": covis, "tours": rows}, indent=1)
    text = report(rows, summary, args.particles, note=args.note, covis=covis, narrators=narrators)
    write_results(out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
