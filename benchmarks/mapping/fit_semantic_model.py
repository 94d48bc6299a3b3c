"""Fit the shipped P(a | C) table (``mapping/data/semantic_model.json``) from simulated annotated tours.

The paper fits the category→appearance factor on annotated floors of the same building; we fit it with
``semmap train-semantics`` on tours of generated floors (seeds 200-205, disjoint from the benchmark's),
whose appearance events come from the simulator's classifiers, so the EM uses *their* confusion
(accuracy 0.8 laser / 0.7 camera, errors uniform). Only ``category_appearance`` is copied into the
shipped model; its laser confusion stays the one measured on held-out ipa maps (``semmap train-laser``).

The same floors give ``fitted_category_prior``: P(C_r) = the room-category frequencies of their rooms, with one
pseudo-count per category (a symmetric Dirichlet(1) posterior mean), read only when ``semantics.category_prior``
is ``fitted``. The paper's factor graph (ICRA 2014 Fig. 4) has no prior factor on C_r, i.e. a uniform one.

    python -m benchmarks.mapping.fit_semantic_model               # both
    python -m benchmarks.mapping.fit_semantic_model --prior-only  # the prior only (no EM, seconds)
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
from mapping.simulation import FloorPlan, generated_floor, simulate_tour

REPO = Path(__file__).resolve().parents[2]
SEEDS = range(200, 206)


def simulated_confusion(accuracy: float, classes: list[str]) -> dict[str, dict[str, float]]:
    """The simulator's classifier: right with ``accuracy``, else another class uniformly."""
    off = (1.0 - accuracy) / (len(classes) - 1)
    return {a: {b: (accuracy if a == b else off) for b in classes} for a in classes}


def room_frequency_prior(floors: list[FloorPlan], categories: tuple[str, ...]) -> dict[str, float]:
    """P(C) = (rooms of category C + 1) / (rooms + K) over ``floors``: their room frequencies, add-one."""
    counts = {c: 1 for c in categories}
    for floor in floors:
        for room in floor.rooms:
            if room.category not in counts:
                raise ValueError(f"rooms.category: {room.category!r} is not a category of the semantic model")
            counts[room.category] += 1
    total = sum(counts.values())
    return {c: n / total for c, n in counts.items()}


def write_prior(doc: dict, categories: tuple[str, ...]) -> None:  # type: ignore[type-arg]
    """Set ``fitted_category_prior`` (and its provenance) of the model document ``doc``."""
    prior = room_frequency_prior([generated_floor(seed=s) for s in SEEDS], categories)
    doc["fitted_category_prior"] = {c: round(v, 6) for c, v in prior.items()}
    doc.setdefault("provenance", {})["fitted_category_prior"] = (
        f"room-category frequencies of generated floors {SEEDS.start}-{SEEDS.stop - 1}, add-one "
        "(benchmarks/mapping/fit_semantic_model.py); read when semantics.category_prior = 'fitted'")


def main(prior_only: bool = False) -> None:
    shipped = REPO / "mapping" / "data" / "semantic_model.json"
    if prior_only:
        doc = json.loads(shipped.read_text())
        write_prior(doc, default_semantic_model().category_names)
        shipped.write_text(json.dumps(doc, indent=1) + "\n")
        print(f"fitted_category_prior {doc['fitted_category_prior']} -> {shipped}")
        return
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
    doc = json.loads(shipped.read_text())
    doc["category_appearance"] = fitted.category_appearance
    doc.setdefault("provenance", {})["category_appearance"] = (
        f"semmap train-semantics on simulated tours of generated floors {SEEDS.start}-{SEEDS.stop - 1} "
        "(benchmarks/mapping/fit_semantic_model.py), EM through the simulated classifiers' confusion (0.8 / 0.7)")
    doc["provenance"]["samples"] = fitted.provenance.get("samples", {})
    write_prior(doc, base.category_names)
    load_semantic_model_check = json.dumps(doc, indent=1) + "\n"
    shipped.write_text(load_semantic_model_check)
    print(f"-> {shipped}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--prior-only", action="store_true", help="write fitted_category_prior only (no EM)")
    main(prior_only=ap.parse_args().prior_only)
