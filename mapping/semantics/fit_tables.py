"""Fit the category→appearance factor P(a | C) from annotated tours (ICRA 2014 §IV-C.1).

The paper trains this factor "using annotated data from several other floors". A tour gives, at each
classifier output q_t (an ``appearance`` event, or the built-in laser classifier on a scan when the tour
has no laser events), the true category c_t of the place (``truth.jsonl``). With the classifier's
confusion P(l | a) the likelihood of q_t given c is Σ_a P(a | c) e_t(a), e_t(a) = Σ_l P(l | a) q_t(l),
so P(a | c) is fitted by EM (the appearance a_t is the latent variable), with a Dirichlet(1 + pseudo)
prior so rare categories stay smooth. Categories with no sample keep the base model's row.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mapping.events import AppearanceEvent, ScanEvent
from mapping.io.sources import open_events
from mapping.io.truth import read_truth
from mapping.semantics.laser_features import model_features
from mapping.semantics.model import SemanticModel, Table
from mapping.semantics.scene_classifier import LinearSceneClassifier

FloatArray = NDArray[np.float64]


def tour_samples(
    tour: str | Path, model: SemanticModel, *, laser: LinearSceneClassifier | None, scan_stride: int = 5
) -> dict[str, list[FloatArray]]:
    """Category → evidence vectors e_t (A,) of one tour (``tour.jsonl`` + ``truth.jsonl``)."""
    truth = read_truth(tour)
    classes = model.appearance_classes
    conf = {s: model.confusion_table(s) for s in ("laser", "camera")}
    external: dict[str, list[tuple[float, FloatArray]]] = defaultdict(list)
    scans: list[ScanEvent] = []
    for ev in open_events(tour):
        if isinstance(ev, AppearanceEvent):
            q = np.array([float(ev.probs.get(c, 0.0)) for c in classes])
            if q.sum() > 0:
                external[ev.source].append((ev.t, conf[ev.source] @ (q / q.sum())))
        elif isinstance(ev, ScanEvent):
            scans.append(ev)
    if "laser" not in external and laser is not None:
        for s in scans[::scan_stride]:
            p = laser.probs_dict(model_features(s.ranges, s.angles(), range_max=s.range_max, names=laser.feature_names))
            external["builtin-laser"].append((s.t, conf["laser"] @ np.array([p.get(c, 0.0) for c in classes])))
    out: dict[str, list[FloatArray]] = defaultdict(list)
    for items in external.values():
        for t, e in items:
            cat = truth.at(t).category
            if cat in model.categories:
                out[cat].append(e)
    return out


def fit_category_appearance(
    samples: dict[str, list[FloatArray]], model: SemanticModel, *, pseudo: float = 1.0, iterations: int = 200
) -> tuple[Table, dict[str, int]]:
    """EM estimate of P(a | c) per category; returns the table and the sample count per category."""
    table = {c: dict(row) for c, row in model.category_appearance.items()}
    counts: dict[str, int] = {}
    for cat in model.categories:
        ev = np.array(samples.get(cat, []))
        counts[cat] = len(ev)
        if len(ev) == 0:
            continue
        theta = np.full(ev.shape[1], 1.0 / ev.shape[1])
        for _ in range(iterations):
            r = theta * ev
            r /= np.maximum(r.sum(axis=1, keepdims=True), 1e-300)
            new = (r.sum(axis=0) + pseudo) / (len(ev) + pseudo * ev.shape[1])
            if np.abs(new - theta).max() < 1e-10:
                theta = new
                break
            theta = new
        theta = np.round(theta, 4)
        theta[np.argmax(theta)] += 1.0 - theta.sum()  # exact row sums after rounding
        table[cat] = {a: float(v) for a, v in zip(model.appearance_classes, theta)}
    return table, counts
