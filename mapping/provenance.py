"""Provenance of a region's semantics (issue 20 item 3): the factors that moved its category and label posterior.

For a region r of the ML particle (:meth:`~mapping.semantic_graph.SemanticGraphMapper.ml_particle`) the factors are
every classifier output on r's nodes (laser or camera, built-in or from a tour ``appearance`` event: one factor per
node and source), every live utterance with a label factor on r's nodes and every live rename correction
(``kind = "correction"``, :mod:`mapping.corrections`) with its factor there. A factor's **effect** is exact: the
region's posterior with every factor minus the posterior the semantic layer computes for r with that one factor
removed (:meth:`~mapping.semantics.factor_graph.FactorGraphSemantics.without_appearance`, or ``retract`` of the
utterance's key on a copy), per category and per label (a label only one side knows counts 0 on the other), and
the change in log-odds log(p / (1 − p)) of the region's most probable category and label. See docs/uncertainty.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mapping.language.parser import parse_utterance
from mapping.semantics.factor_graph import FactorGraphSemantics

if TYPE_CHECKING:
    from mapping.semantic_graph import SemanticGraphMapper

_TINY = 1e-300


@dataclass(frozen=True)
class Posterior:
    """A region's category and label distributions, by name."""

    category: dict[str, float]
    labels: dict[str, float]


def posterior(layer: FactorGraphSemantics, region: int) -> Posterior:
    return Posterior(category=_named(layer.categories, layer.category_distribution(region)),
                     labels=_named(layer.labels, layer.label_distribution(region)))


def _named(names: Sequence[str], p: NDArray[np.float64]) -> dict[str, float]:
    return {n: float(v) for n, v in zip(names, p)}


def _log_odds(d: dict[str, float], name: str) -> float:
    """log(p / (1 − p)) of ``name``, 1 − p summed from the other entries (no cancellation near p = 1)."""
    p = d.get(name, 0.0)
    rest = sum(v for k, v in d.items() if k != name)
    return float(np.log(max(p, _TINY)) - np.log(max(rest, _TINY)))


def effect(full: Posterior, without: Posterior) -> dict[str, Any]:
    """How much a factor moved the posterior: ``full`` minus ``without`` (see the module doc)."""
    top_c = max(full.category, key=full.category.__getitem__)
    top_l = max(full.labels, key=full.labels.__getitem__)
    return {
        "category": {k: full.category.get(k, 0.0) - without.category.get(k, 0.0)
                     for k in dict.fromkeys([*full.category, *without.category])},
        "labels": {k: full.labels.get(k, 0.0) - without.labels.get(k, 0.0)
                   for k in dict.fromkeys([*full.labels, *without.labels])},
        "top_category": top_c,
        "top_category_log_odds": _log_odds(full.category, top_c) - _log_odds(without.category, top_c),
        "top_label": top_l,
        "top_label_log_odds": _log_odds(full.labels, top_l) - _log_odds(without.labels, top_l),
    }  # fmt: skip


def region_utterances(layer: FactorGraphSemantics, members: Sequence[int]) -> list[str]:
    """Keys of the label factors on ``members``, in first-seen order (node order)."""
    keys: dict[str, None] = {}
    for n in sorted(members):
        for k, _ in layer.labels_at(n):
            keys.setdefault(k, None)
    return list(keys)


def region_provenance(mapper: SemanticGraphMapper, region: int) -> dict[str, Any]:
    """The provenance of ``region`` of the ML particle (JSON-ready: ``RegionProvenance`` in server/models.py).
    LookupError naming the region when the ML particle has no such region."""
    p = mapper.ml_particle()
    members = p.topology.members.get(region)
    if not members:
        have = ", ".join(str(r) for r in sorted(r for r, m in p.topology.members.items() if m)) or "none"
        raise LookupError(f"region: {region} is not a region of the ML particle (its regions: {have})")
    layer = p.semantics
    out: dict[str, Any] = {"region": region, "particle": p.id, "nodes": sorted(members), "factors": []}
    if not isinstance(layer, FactorGraphSemantics):  # a layer with no evidence (UniformSemantics): no factors
        out.update(category=_named(layer.categories, layer.category_distribution(region)),
                   labels=_named(layer.labels, layer.label_distribution(region)))
        return out
    full = posterior(layer, region)
    out.update(category=full.category, labels=full.labels)
    inside = set(members)
    for key in region_utterances(layer, members):
        corrected = key.startswith("correction:")  # a rename (mapping.corrections): a label factor like an utterance's
        index = int(key.rpartition(":")[2]) if key.startswith("utterance:") or corrected else None
        if corrected:
            text = f"rename: {mapper.corrections.events[index].label}"  # type: ignore[index]
        else:
            text = mapper.utterances[index][0].text if index is not None and index < len(mapper.utterances) else ""
        factors = [{"node": n, "word": w, "p": rho, "place": place}
                   for place, n, w, rho in layer.label_factors(key) if n in inside]
        gone = layer.copy()
        gone.retract(key)
        out["factors"].append({
            "kind": "correction" if corrected else "utterance", "key": key,
            ("correction" if corrected else "utterance"): index, "text": text,
            "parse": parse_utterance(text).kind if text and not corrected else None,
            "grounding_probability": max(f["p"] for f in factors), "grounding": factors,
            "effect": effect(full, posterior(gone, region)),
        })  # fmt: skip
    for node, source, builtin in layer.appearance_outputs(region):
        gone = layer.without_appearance(node, source, builtin)
        out["factors"].append({"kind": "appearance", "source": source, "node": node, "builtin": builtin,
                               "effect": effect(full, posterior(gone, region))})  # fmt: skip
    return out
