"""Fit the shipped P(a | C) table (``mapping/data/semantic_model.json``) from simulated annotated tours.

The paper fits the category→appearance factor on annotated floors of the same building; we fit it with
``semmap train-semantics`` on tours of generated floors (seeds 200-205, disjoint from the benchmark's),
whose appearance events come from the simulator's classifiers, so the EM uses *their* confusion
(accuracy 0.8 laser / 0.7 camera, errors uniform). Only ``category_appearance`` is copied into the
shipped model; its laser confusion stays the one measured on held-out ipa maps (``semmap train-laser``).

    python -m benchmarks.mapping.fit_semantic_model
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from mapping.cli import app
from mapping.config import SimulationConfig
from mapping.semantics import default_semantic_model, load_semantic_model
from mapping.simulation import generated_floor, simulate_tour

REPO = Path(__file__).resolve().parents[2]
SEEDS = range(200, 206)


def simulated_confusion(accuracy: float, classes: list[str]) -> dict[str, dict[str, float]]:
    """The simulator's classifier: right with ``accuracy``, else another class uniformly."""
    off = (1.0 - accuracy) / (len(classes) - 1)
    return {a: {b: (accuracy if a == b else off) for b in classes} for a in classes}


def main() -> None:
    sim = SimulationConfig()
    base = default_semantic_model()
    classes = base.appearance_classes
    sim_model = base.with_tables(confusion={"laser": simulated_confusion(sim.laser_classifier_accuracy, classes),
                                            "camera": simulated_confusion(sim.camera_classifier_accuracy, classes)})
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        data = json.loads(sim_model.to_json())
        data.pop("vocabulary")
        data["categories"] = base.categories
        (t / "sim_model.json").write_text(json.dumps(data))
        tours = [str(simulate_tour(generated_floor(seed=s), config=sim, rng=np.random.default_rng(s)).write(t / f"t{s}"))
                 for s in SEEDS]
        res = CliRunner().invoke(app, ["train-semantics", *tours, "--model", str(t / "sim_model.json"),
                                       "--out", str(t / "fitted.json")])
        print(res.output)
        if res.exit_code != 0:
            raise SystemExit(res.exit_code)
        fitted = load_semantic_model(t / "fitted.json")
    shipped = REPO / "mapping" / "data" / "semantic_model.json"
    doc = json.loads(shipped.read_text())
    doc["category_appearance"] = fitted.category_appearance
    doc.setdefault("provenance", {})["category_appearance"] = (
        f"semmap train-semantics on simulated tours of generated floors {SEEDS.start}-{SEEDS.stop - 1} "
        "(benchmarks/mapping/fit_semantic_model.py), EM through the simulated classifiers' confusion (0.8 / 0.7)")
    doc["provenance"]["samples"] = fitted.provenance.get("samples", {})
    load_semantic_model_check = json.dumps(doc, indent=1) + "\n"
    shipped.write_text(load_semantic_model_check)
    print(f"-> {shipped}")


if __name__ == "__main__":
    # No options: --help prints what the benchmark does and writes.
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
