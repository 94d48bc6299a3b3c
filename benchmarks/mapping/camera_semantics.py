"""Semantic accuracy with the shipped camera model: laser only / camera only / both, without and with language.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.camera_semantics [--maps office_a,...] [--seeds 0] [--particles 3]

Simulated guided tours (simulator defaults, camera frames rendered at 1 Hz, no simulated ``appearance`` events)
of the ipa buildings held out from BOTH shipped classifiers (``HELD_OUT_MAPS``: neither the laser nor the camera
model saw them), mapped by ``SemanticGraphMapper`` with the built-in classifiers, in four modes:

- ``laser``: the shipped laser classifier on each node's scan, camera off, utterances removed;
- ``camera``: the shipped camera classifier on each frame, laser off, utterances removed;
- ``both``: both classifiers, utterances removed;
- ``both_language``: both classifiers and the guide's narration grounded (language on).

Each source's evidence goes through its own held-out confusion (``confusion.laser`` / ``confusion.camera`` of
``mapping/data/semantic_model.json``). Score = semantic accuracy of ``evaluate_map`` (per true region, mean over
its nodes of the cosine of the map's category distribution with the one-hot truth; averaged over regions).
Writes ``benchmarks/results/camera_semantics.{json,md}``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.provenance import write_results
from mapping.config import LanguageConfig, ParticleConfig, SemanticsConfig, SemmapConfig, SimulationConfig
from mapping.evaluation.map_metrics import evaluate_map
from mapping.io.tour_log import read_tour
from mapping.io.truth import Truth
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantics.laser_data import HELD_OUT_MAPS
from mapping.simulation import ipa_floor, simulate_tour

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results"
MODES = ("laser", "camera", "both", "both_language")
DIGEST = "sha256:" + "0" * 64


def mode_config(mode: str, particles: int, seed: int) -> SemmapConfig:
    laser = None if mode == "camera" else "builtin"
    camera = None if mode == "laser" else "builtin"
    return SemmapConfig(
        particles=ParticleConfig(count=particles, seed=seed),
        semantics=SemanticsConfig(laser_classifier=laser, camera_classifier=camera),
        language=LanguageConfig(enabled=mode == "both_language"),
    )


def run_building(name: str, seed: int, particles: int) -> dict[str, object]:
    sim = SimulationConfig(images=True, appearance_rate_hz=0.0)
    floor = ipa_floor(name)
    tour = simulate_tour(floor, config=sim, rng=np.random.default_rng(seed))
    row: dict[str, object] = {"map": name, "seed": seed, "images": len(tour.images), "scans": len(tour.truth),
                              "rooms_visited": len(set(tour.plan.visits))}
    with tempfile.TemporaryDirectory(prefix="camera-bench-") as tmp:
        folder = tour.write(Path(tmp) / "tour")
        events = list(read_tour(folder))  # image events carry where they came from: the frames resolve
        truth = Truth(tour.truth)
        for mode in MODES:
            evs = [e for e in events if mode == "both_language" or e.type != "utterance"]
            t0 = time.perf_counter()
            mapper = SemanticGraphMapper(mode_config(mode, particles, seed)).run(evs)
            doc = semantic_map(mapper, input_digest=DIGEST)
            met = evaluate_map(doc, truth)
            row[mode] = round(float(met.semantic_accuracy), 4)
            row[f"{mode}_s"] = round(time.perf_counter() - t0, 1)
            print(f"{name} seed {seed} {mode:14s} nodes {len(doc.nodes)} regions {len(doc.regions)} "
                  f"semantic {met.semantic_accuracy:.3f} ({row[f'{mode}_s']} s)", flush=True)
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--maps", default=",".join(HELD_OUT_MAPS), help="held-out ipa buildings")
    ap.add_argument("--seeds", default="0", help="tour seeds (comma-separated)")
    ap.add_argument("--particles", type=int, default=3)
    ap.add_argument("--out", default="camera_semantics", help="result file stem in benchmarks/results/")
    args = ap.parse_args()
    maps = [m for m in args.maps.split(",") if m]
    seeds = [int(s) for s in args.seeds.split(",")]
    rows = [run_building(m, s, args.particles) for s in seeds for m in maps]
    mean = {m: float(np.mean([r[m] for r in rows])) for m in MODES}
    gain = [float(r["both"]) - float(r["laser"]) for r in rows]  # type: ignore[arg-type]
    worst = min(rows, key=lambda r: float(r["both"]))  # type: ignore[arg-type]
    worst_gain = min(rows, key=lambda r: float(r["both"]) - float(r["laser"]))  # type: ignore[arg-type]
    out = {"maps": maps, "seeds": seeds, "particles": args.particles, "modes": list(MODES), "mean": mean,
           "camera_gain_over_laser": {"mean": float(np.mean(gain)), "buildings_better": sum(g > 0 for g in gain),
                                      "buildings_worse": sum(g < 0 for g in gain)},
           "worst_building_both": {"map": worst["map"], "seed": worst["seed"], "both": worst["both"]},
           "worst_gain": {"map": worst_gain["map"], "seed": worst_gain["seed"],
                          "gain": float(worst_gain["both"]) - float(worst_gain["laser"])},  # type: ignore[arg-type]
           "rows": rows}
    write_results(RESULTS / f"{args.out}.json", out, indent=1)
    lines = [
        "# Semantic accuracy with the shipped camera model (held-out ipa buildings)", "",
        f"Buildings {', '.join(maps)} (held out from both shipped classifiers), tour seeds {seeds}, "
        f"{args.particles} particles, simulator defaults with camera frames at 1 Hz and no simulated appearance "
        "events. `laser` / `camera` / `both`: the built-in classifiers, utterances removed; `both_language`: both "
        "and the narration grounded. Score = semantic accuracy (%, `evaluate_map`: cosine of each true region's "
        "category distribution with its one-hot category, averaged over regions).", "",
        "| building | seed | " + " | ".join(MODES) + " | both − laser |", "|---|---|" + "---|" * (len(MODES) + 1),
    ]
    for r in rows:
        lines.append(f"| {r['map']} | {r['seed']} | " + " | ".join(f"{100 * float(r[m]):.1f}" for m in MODES)  # type: ignore[arg-type]
                     + f" | {100 * (float(r['both']) - float(r['laser'])):+.1f} |")  # type: ignore[arg-type]
    lines.append("| **mean** | | " + " | ".join(f"**{100 * mean[m]:.1f}**" for m in MODES)
                 + f" | **{100 * out['camera_gain_over_laser']['mean']:+.1f}** |")  # type: ignore[index]
    lines += ["", f"The camera adds accuracy over laser only in {out['camera_gain_over_laser']['buildings_better']} "  # type: ignore[index]
              f"of {len(rows)} tours (worse in {out['camera_gain_over_laser']['buildings_worse']}); "  # type: ignore[index]
              f"worst building (both): {worst['map']} seed {worst['seed']} at {100 * float(worst['both']):.1f} %; "  # type: ignore[arg-type]
              f"smallest gain: {worst_gain['map']} seed {worst_gain['seed']} "
              f"({100 * out['worst_gain']['gain']:+.1f}).", ""]  # type: ignore[index]
    write_results(RESULTS / f"{args.out}.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
