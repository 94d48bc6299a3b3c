"""Semantic accuracy by category without language (ICRA 2014 Table II, "Without Lang"), and pie charts.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.semantic_accuracy [--floors 1,2,3,4] [--particles 10]

Simulated tours of generated floors (simulator defaults: laser classifier accuracy 0.8, camera 0.7, each
wrong class equally likely; utterances removed), mapped by ``SemanticGraphMapper`` with the factor-graph
layer, in four modes:

- ``laser``: only the tour's laser ``appearance`` events; ``camera``: only camera events; ``both``;
  in these the semantic model's confusion tables are the simulator's (0.8 / 0.7) and the built-in
  classifiers are off;
- ``builtin_laser``: no appearance events at all; the shipped laser classifier runs on every node's scan,
  with the shipped model (its held-out ipa confusion).

Semantic accuracy per true region = mean over its nodes of cos(map category distribution, one-hot truth)
(``mapping.evaluation.map_metrics.evaluate_map``), averaged per category over all regions of all tours.
Writes ``benchmarks/results/semantic_accuracy.{json,md}`` and the pie-chart figures
``semantic_pies_map.png`` (Fig. 1/6: every region's category distribution at its mean node) and
``semantic_pies_regions.png`` (one region per category, appearance only) and ``semantic_fig7_lounge.png``
(Fig. 7: a lounge's pie without and with an egocentric label). ``--figures-only`` redraws the figures.
"""

from __future__ import annotations

import argparse
import math
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from benchmarks.provenance import write_results
from mapping.config import ParticleConfig, SemanticsConfig, SemmapConfig, SimulationConfig
from mapping.evaluation.map_metrics import evaluate_map
from mapping.io.truth import Truth
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantics import default_semantic_model
from mapping.semantics.builtin import semantic_layer_factory
from mapping.simulation import generated_floor, simulate_tour

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results"

MODES = ("laser", "camera", "both", "builtin_laser")
CATS = ("conference_room", "elevator_lobby", "hallway", "lab", "lounge", "office")
COLOURS = {"conference_room": (228, 26, 28), "elevator_lobby": (55, 126, 184), "hallway": (77, 175, 74),
           "lab": (152, 78, 163), "lounge": (255, 200, 0), "office": (166, 86, 40)}
DIGEST = "sha256:" + "0" * 64


def simulated_confusion(accuracy: float, classes: list[str]) -> dict[str, dict[str, float]]:
    off = (1.0 - accuracy) / (len(classes) - 1)
    return {a: {b: (accuracy if a == b else off) for b in classes} for a in classes}


def run_mode(tour, mode: str, *, particles: int):  # type: ignore[no-untyped-def]
    sim = SimulationConfig()
    events = [e for e in tour.events if e.type != "utterance"]
    if mode == "builtin_laser":
        events = [e for e in events if e.type != "appearance"]
        model = default_semantic_model()
        sem_cfg = SemanticsConfig()
    else:
        keep = {"laser": {"laser"}, "camera": {"camera"}, "both": {"laser", "camera"}}[mode]
        events = [e for e in events if e.type != "appearance" or e.source in keep]
        base = default_semantic_model()
        model = base.with_tables(confusion={
            "laser": simulated_confusion(sim.laser_classifier_accuracy, base.appearance_classes),
            "camera": simulated_confusion(sim.camera_classifier_accuracy, base.appearance_classes)})
        sem_cfg = SemanticsConfig(laser_classifier=None)
    cfg = SemmapConfig(particles=ParticleConfig(count=particles), semantics=sem_cfg)
    t0 = time.perf_counter()
    mapper = SemanticGraphMapper(cfg, semantics=semantic_layer_factory(sem_cfg, model)).run(events)
    dt = time.perf_counter() - t0
    doc = semantic_map(mapper, input_digest=DIGEST)
    return doc, evaluate_map(doc, Truth(tour.truth)), dt, mapper


def pie(draw: ImageDraw.ImageDraw, cx: float, cy: float, r: float, dist: dict[str, float]) -> None:
    start = -90.0
    for c in CATS:
        sweep = 360.0 * dist.get(c, 0.0)
        if sweep > 0.2:
            draw.pieslice([cx - r, cy - r, cx + r, cy + r], start, start + sweep, fill=COLOURS[c])
        start += sweep
    draw.ellipse([cx - r, cy - r, cx + r, cy + r], outline=(0, 0, 0))


def legend(draw: ImageDraw.ImageDraw, x: int, y: int) -> None:
    for i, c in enumerate(CATS):
        draw.rectangle([x, y + 16 * i, x + 12, y + 16 * i + 12], fill=COLOURS[c])
        draw.text((x + 18, y + 16 * i), c, fill=(0, 0, 0))


def map_figure(doc, tour, path: Path, title: str) -> None:  # type: ignore[no-untyped-def]
    """Fig. 1/6 style: the floor, the ML particle's nodes drawn at their TRUE poses (so each pie sits in the room
    its nodes were in, whatever the map's drift), a pie of each region's category distribution at its mean node."""
    floor = tour.floor
    scale = 14.0  # px per metre
    w, h = floor.extent
    img = Image.new("RGB", (int(w * scale) + 180, int(h * scale) + 40), "white")
    grey = Image.fromarray(np.where(floor.occupied, 90, 255).astype(np.uint8)).resize(
        (int(w * scale), int(h * scale)), Image.NEAREST)
    img.paste(grey.convert("RGB"), (0, 30))
    draw = ImageDraw.Draw(img)
    draw.text((4, 4), title, fill=(0, 0, 0))
    # Map frame → floor frame through the truth frame (the map frame is the first node's odometry frame).
    sx, sy, st = tour.start_pose
    c, s = math.cos(st), math.sin(st)

    def to_px(x: float, y: float) -> tuple[float, float]:
        wx, wy = sx + c * x - s * y, sy + s * x + c * y
        return wx * scale, 30 + (h - wy) * scale

    truth = Truth(tour.truth)
    true_xy = {n.id: (truth.at(n.t).x, truth.at(n.t).y) for n in doc.nodes}
    for n in doc.nodes:
        px, py = to_px(*true_xy[n.id])
        draw.ellipse([px - 1.5, py - 1.5, px + 1.5, py + 1.5], fill=(120, 120, 120))
    for r in doc.regions:
        pts = np.array([true_xy[i] for i in r.nodes])
        px, py = to_px(*pts.mean(axis=0))
        pie(draw, px, py, 7 + 2 * math.sqrt(len(r.nodes)), r.category)
    legend(draw, int(w * scale) + 10, 40)
    img.save(path)


def region_figure(doc, metrics, path: Path) -> None:  # type: ignore[no-untyped-def]
    """Fig. 7a style: the category pie of the best-matching map region of one true region per category."""
    img = Image.new("RGB", (140 * len(CATS) + 160, 190), "white")
    draw = ImageDraw.Draw(img)
    dists = {r.id: r.category for r in doc.regions}
    x = 10
    for cat in CATS:
        rs = [r for r in metrics.by_region if r.category == cat]
        if not rs:
            continue
        best = max(rs, key=lambda r: r.nodes)
        pie(draw, x + 60, 95, 55, dists[best.best_region])
        draw.text((x, 160), f"{best.region}: {cat}", fill=(0, 0, 0))
        draw.text((x, 174), f"accuracy {best.semantic_accuracy:.2f}", fill=(0, 0, 0))
        x += 140
    draw.text((10, 5), "appearance only (laser + camera), no language", fill=(0, 0, 0))
    legend(draw, x + 10, 30)
    img.save(path)


def fig7_figure(mapper, metrics, tour, path: Path) -> None:  # type: ignore[no-untyped-def]
    """Fig. 7: a lounge region's category pie (a) from appearance only, (b) after the egocentric label the guide
    would give it ("this is the <word>", correspondence 0.8, §IV-C.2), on a copy of the ML particle's layer."""
    p = mapper.ml_particle()
    lounges = [r for r in metrics.by_region if r.category == "lounge"] or list(metrics.by_region)
    best = max(lounges, key=lambda r: r.nodes)
    region = best.best_region
    room = next(rm for rm in tour.floor.rooms if rm.id == best.region)
    word = tour.labels[room.index]
    with_label = p.semantics.copy()
    with_label.observe_label(p.topology.members[region][0], word, 0.8, key="fig7")
    img = Image.new("RGB", (470, 200), "white")
    draw = ImageDraw.Draw(img)
    for i, (dist, title) in enumerate([(p.semantics.category_distribution(region), "(a) appearance only"),
                                       (with_label.category_distribution(region), f'(b) + "this is the {word}"')]):
        pie(draw, 80 + 160 * i, 95, 60, dict(zip(p.semantics.categories, dist.tolist())))
        draw.text((20 + 160 * i, 170), title, fill=(0, 0, 0))
    draw.text((10, 5), f"true {best.region} ({room.category}) -> map region {region}", fill=(0, 0, 0))
    legend(draw, 340, 40)
    img.save(path)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--floors", default="1,2,3,4")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--figures-only", action="store_true", help="first floor, 'both' mode: figures, no table")
    args = ap.parse_args()
    seeds = [int(s) for s in args.floors.split(",")]
    per_region: dict[str, dict[str, list[float]]] = {m: defaultdict(list) for m in MODES}
    overall: dict[str, list[float]] = defaultdict(list)
    times: dict[str, list[float]] = defaultdict(list)
    sim = SimulationConfig()
    for seed in seeds:
        tour = simulate_tour(generated_floor(seed=seed), config=sim, rng=np.random.default_rng(seed))
        for mode in (("both",) if args.figures_only else MODES):
            doc, met, dt, mapper = run_mode(tour, mode, particles=args.particles)
            for r in met.by_region:
                per_region[mode][r.category].append(r.semantic_accuracy)
            overall[mode].append(met.semantic_accuracy)
            times[mode].append(1000 * dt / max(len(doc.nodes), 1))
            print(f"floor {seed} {mode:14s} nodes {len(doc.nodes)} regions {len(doc.regions)} "
                  f"semantic {met.semantic_accuracy:.3f} ({times[mode][-1]:.1f} ms/node)", flush=True)
            if seed == seeds[0] and mode == "both":
                map_figure(doc, tour, RESULTS / "semantic_pies_map.png",
                           f"generated floor {seed}: ML particle regions at true node positions, category pies (laser + camera, no language)")
                region_figure(doc, met, RESULTS / "semantic_pies_regions.png")
                fig7_figure(mapper, met, tour, RESULTS / "semantic_fig7_lounge.png")
                if args.figures_only:
                    return
    table = {m: {c: (float(np.mean(v)) if (v := per_region[m].get(c)) else None) for c in CATS} for m in MODES}
    counts = {c: len(per_region["both"].get(c, [])) for c in CATS}
    out = {"floors": seeds, "particles": args.particles,
           "simulated_classifiers": {"laser_accuracy": sim.laser_classifier_accuracy,
                                     "camera_accuracy": sim.camera_classifier_accuracy,
                                     "wrong_class": "uniform over the other two", "top_probability": "U(0.5, 0.95)"},
           "by_category": table, "regions_per_category": counts,
           "mean_over_regions": {m: float(np.mean([x for v in per_region[m].values() for x in v])) for m in MODES},
           "ms_per_node": {m: float(np.median(times[m])) for m in MODES}}
    write_results(RESULTS / "semantic_accuracy.json", out, indent=1)
    lines = [
        "# Semantic accuracy without language (ICRA 2014 Table II), simulated tours", "",
        f"Generated floors {seeds}, default tours, {args.particles} particles, utterances removed. Simulated "
        f"classifiers: laser correct {sim.laser_classifier_accuracy:.0%}, camera {sim.camera_classifier_accuracy:.0%} "
        "(each wrong class equally likely, top probability U(0.5, 0.95)); `builtin_laser` = no appearance events, "
        "the shipped laser classifier on each node's scan. Score = cosine of the node's region category "
        "distribution with the true one-hot category, averaged per region then per category (%).", "",
        "| category | regions | " + " | ".join(MODES) + " |", "|---|---|" + "---|" * len(MODES),
    ]
    for c in CATS:
        cells = [f"{100 * table[m][c]:.1f}" if table[m][c] is not None else "–" for m in MODES]
        lines.append(f"| {c} | {counts[c]} | " + " | ".join(cells) + " |")
    lines.append("| **all regions** | " + str(sum(counts.values())) + " | "
                 + " | ".join(f"{100 * out['mean_over_regions'][m]:.1f}" for m in MODES) + " |")
    lines += ["", "Paper, without language (S3 / MF): conference 8.8 / 15.1, elevator lobby 18.8 / 12.8, hallway "
              "44.5 / 58.5, lab 11.8 / 27.2, lounge 28.6 / 36.6, office 78.1 / 45.6.", "",
              "Mapper cost (median ms per node, all particles; shared 2-core machine under load, so only "
              "indicative — the layer's own cost is in bp_speed.md): "
              + ", ".join(f"{m} {out['ms_per_node'][m]:.1f}" for m in MODES), "",
              "Figures: `semantic_pies_map.png` (Fig. 1/6 style), `semantic_pies_regions.png` (Fig. 7a style)."]
    write_results(RESULTS / "semantic_accuracy.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
