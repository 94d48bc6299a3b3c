"""Mapper reads for the chat: every utterance with what it was grounded to, and the regions' distributions
before and after one (module-level functions, called in the mapper's process like ``server.views``)."""

from __future__ import annotations

from typing import Any

from mapping.semantic_graph import SemanticGraphMapper

#: region id -> {"labels": {name: p}, "category": {name: p}} of the ML particle (normalised)
RegionSnapshot = dict[int, dict[str, dict[str, float]]]


def _named(names: tuple[str, ...], probs: Any) -> dict[str, float]:
    total = float(sum(probs))
    return {n: float(p) / total for n, p in zip(names, probs)} if total > 0 else {}


def region_snapshot(mapper: SemanticGraphMapper) -> RegionSnapshot:
    """Label and category distributions of every region of the ML particle ({} before the first node)."""
    if not mapper.nodes:
        return {}
    ml = mapper.ml_particle()
    sem = ml.semantics
    return {
        r: {"labels": _named(sem.labels, sem.label_distribution(r)),
            "category": _named(sem.categories, sem.category_distribution(r))}
        for r in ml.topology.regions()
    }  # fmt: skip


def utterance_groundings(mapper: SemanticGraphMapper) -> list[dict[str, Any]]:
    """Every utterance the mapper has heard, in order: index, time, text, the node it was said at (-1: before
    the first), whether it was taken back, and its latest grounding in the ML particle (one entry per clause:
    the label, the referent regions with P(Φ = 1), or why the clause attached nothing), None when it was not
    grounded (said before the first node, rejected by the parser, or language off)."""
    heard = getattr(mapper.narration, "heard", {}) if mapper.narration is not None else {}
    ml_id = mapper.ml_particle().id if mapper.particles else None
    out = []
    for k, (event, node) in enumerate(mapper.utterances):
        h = heard.get(f"utterance:{k}")
        clauses = getattr(h, "groundings", {}).get(ml_id) if h is not None else None
        grounding = None
        if clauses is not None and getattr(h.parse, "usable", True):
            grounding = [
                {"label": g.label, "regions": {str(r): float(p) for r, p in sorted(g.regions.items())},
                 "skipped": g.skipped}
                for g in clauses
            ]  # fmt: skip
        out.append({"utterance": k, "t": float(event.t), "text": event.text, "node": int(node),
                    "withdrawn": k in mapper.withdrawn, "grounding": grounding})  # fmt: skip
    return out
