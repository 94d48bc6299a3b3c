"""Semantic accuracy with the built-in laser classifier only, for one laser model (run once per model to compare).

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.laser_model_semantics --name before \\
        --model OLD_CLASSIFIER.json,OLD_SEMANTIC_MODEL.json [--floors 1,2] [--particles 10]

The ``builtin_laser`` mode of ``benchmarks.mapping.semantic_accuracy`` (generated floors, default tours,
utterances and appearance events removed, the laser classifier on every node's scan) with the given classifier;
the model's held-out confusion (the ``confusion.laser`` of the given semantic model file, the table ``semmap
train-laser --update-model`` writes) replaces the shipped one, so a classifier and its confusion travel together.
``--model`` defaults to the shipped pair. Writes ``benchmarks/results/laser_model_semantics_<name>.{json,md}``.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.mapping.semantic_accuracy import CATS, DIGEST, RESULTS
from benchmarks.provenance import write_results
from mapping.config import ParticleConfig, SemanticsConfig, SemmapConfig, SimulationConfig
from mapping.evaluation.map_metrics import evaluate_map
from mapping.io.truth import Truth
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantics import default_semantic_model
from mapping.semantics.builtin import semantic_layer_factory
from mapping.simulation import generated_floor, simulate_tour

DATA = Path(__file__).resolve().parents[2] / "mapping" / "data"
SHIPPED = f"{DATA / 'laser_classifier.json'},{DATA / 'semantic_model.json'}"


def run(tour, classifier: str, confusion: dict, particles: int):  # type: ignore[no-untyped-def]
    events = [e for e in tour.events if e.type not in ("utterance", "appearance")]
    model = default_semantic_model().with_tables(confusion={"laser": confusion})
    sem = SemanticsConfig(laser_classifier=classifier)
    cfg = SemmapConfig(particles=ParticleConfig(count=particles), semantics=sem)
    mapper = SemanticGraphMapper(cfg, semantics=semantic_layer_factory(sem, model)).run(events)
    return evaluate_map(semantic_map(mapper, input_digest=DIGEST), Truth(tour.truth))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--name", required=True, help="names the result files")
    ap.add_argument("--model", default=SHIPPED, help="CLASSIFIER.json,SEMANTIC_MODEL.json (default: shipped)")
    ap.add_argument("--floors", default="1,2")
    ap.add_argument("--particles", type=int, default=10)
    args = ap.parse_args()
    floors = [int(s) for s in args.floors.split(",")]
    clf, model_file = args.model.split(",")
    confusion = json.loads(Path(model_file).read_text())["confusion"]["laser"]
    per_region: dict[str, list[float]] = defaultdict(list)
    per_floor: list[float] = []
    for seed in floors:
        tour = simulate_tour(generated_floor(seed=seed), config=SimulationConfig(), rng=np.random.default_rng(seed))
        met = run(tour, clf, confusion, args.particles)
        for r in met.by_region:
            per_region[r.category].append(r.semantic_accuracy)
        per_floor.append(met.semantic_accuracy)
        print(f"floor {seed}: semantic {met.semantic_accuracy:.3f}", flush=True)
    table = {c: (float(np.mean(x)) if (x := per_region.get(c)) else None) for c in CATS}
    mean = float(np.mean([x for xs in per_region.values() for x in xs]))
    write_results(RESULTS / f"laser_model_semantics_{args.name}.json",
                  {"floors": floors, "particles": args.particles, "model": args.model, "by_category": table,
                   "regions": {c: len(per_region.get(c, [])) for c in CATS}, "mean_over_regions": mean,
                   "per_floor": per_floor})
    lines = [f"# Semantic accuracy with the built-in laser classifier only: {args.name}", "",
             f"Generated floors {floors}, default tours, {args.particles} particles, utterances and appearance events "
             f"removed (`semantic_accuracy`'s `builtin_laser` mode); model `{args.model}` with its own held-out "
             "confusion. Cosine score per region, averaged per category (%).", "",
             "| category | regions | semantic accuracy |", "|---|---|---|"]
    for c in CATS:
        lines.append(f"| {c} | {len(per_region.get(c, []))} | "
                     + (f"{100 * table[c]:.1f}" if table[c] is not None else "–") + " |")
    lines.append(f"| **all regions** | {sum(len(x) for x in per_region.values())} | {100 * mean:.1f} |")
    lines += ["", "Per floor (map semantic accuracy, %): "
              + "; ".join(f"floor {s}: {100 * v:.1f}" for s, v in zip(floors, per_floor))]
    write_results(RESULTS / f"laser_model_semantics_{args.name}.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
