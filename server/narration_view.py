"""Snapshot reads for the chat: every utterance with what it was grounded to, and the regions' distributions
before and after one (module-level functions of a :class:`~mapping.snapshot.MapSnapshot`, called in the mapper's
process like ``server.views``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from mapping.snapshot import MapSnapshot

#: region id -> {"labels": {name: p}, "category": {name: p}} of the ML particle (normalised)
RegionSnapshot = dict[int, dict[str, dict[str, float]]]


def _named(names: tuple[str, ...], probs: np.ndarray) -> dict[str, float]:
    total = float(np.sum(probs))
    return {n: float(p) / total for n, p in zip(names, probs)} if total > 0 else {}


def region_snapshot(snap: MapSnapshot) -> RegionSnapshot:
    """Label and category distributions of every region of the ML particle ({} before the first node)."""
    if not snap.nodes:
        return {}
    ml = snap.ml
    return {r.id: {"labels": _named(ml.labels, r.labels), "category": _named(ml.categories, r.category)}
            for r in ml.regions}  # fmt: skip


def utterance_groundings(snap: MapSnapshot) -> list[dict[str, Any]]:
    """Every utterance the mapper has heard, in order (:class:`~mapping.snapshot.UtteranceSnapshot`), as the
    ``GET /api/sessions/{id}/utterances`` rows: index, time, text, node, taken back, and its grounding."""
    return [
        {"utterance": u.index, "t": u.t, "text": u.text, "node": u.node, "withdrawn": u.withdrawn,
         "grounding": None if u.grounding is None else [
             {"label": g.label, "regions": {str(r): p for r, p in g.regions}, "skipped": g.skipped}
             for g in u.grounding
         ]}
        for u in snap.utterances
    ]  # fmt: skip
