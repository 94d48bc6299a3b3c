"""Snapshot reads for the chat: every utterance with what it was grounded to, and the regions' distributions
before and after one (module-level functions of a :class:`~mapping.snapshot.MapSnapshot`, called in the mapper's
process like ``server.views``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from mapping.snapshot import MapSnapshot, UtteranceSnapshot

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


def _parse(u: UtteranceSnapshot) -> dict[str, Any] | None:
    return None if u.parse is None else u.parse.model_dump(mode="json")


def utterance_parse(snap: MapSnapshot, index: int) -> dict[str, Any] | None:
    """The mapper's parse of utterance ``index`` as JSON (None: language off, or no such utterance)."""
    return _parse(snap.utterances[index]) if 0 <= index < len(snap.utterances) else None


def parse_reason(parse: dict[str, Any] | None) -> str | None:
    """Why an utterance with this parse (:func:`utterance_parse`) was not understood, or None when it was."""
    if parse is None:
        return "text: not understood"
    reason = parse.get("reason") or parse.get("rejection")
    return reason if isinstance(reason, str) and reason else None


def utterance_groundings(snap: MapSnapshot) -> list[dict[str, Any]]:
    """Every utterance the mapper has heard, in order (:class:`~mapping.snapshot.UtteranceSnapshot`), as the
    ``GET /api/sessions/{id}/utterances`` rows: index, time, text, node, taken back, its parse (made once, by the
    mapper's narration) and its grounding."""
    return [
        {"utterance": u.index, "t": u.t, "text": u.text, "node": u.node, "withdrawn": u.withdrawn, "parse": _parse(u),
         "grounding": None if u.grounding is None else [
             {"label": g.label, "regions": {str(r): p for r, p in g.regions}, "skipped": g.skipped}
             for g in u.grounding
         ]}
        for u in snap.utterances
    ]  # fmt: skip
