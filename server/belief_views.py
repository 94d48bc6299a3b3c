"""Reads over all of a session's particles (issue 20), through the mapper's public :meth:`belief` only: the distinct
hypotheses, "where is X" and "which region am I in" as distributions, and the sentences the chat box shows.

The ``*_view`` functions run in the mapper's host (:meth:`server.live_session.LiveSession.read`) and return
JSON-ready data; the sentences are made from that data in the web process.
"""

from __future__ import annotations

from typing import Any

from mapping.semantic_graph import SemanticGraphMapper


def hypotheses_view(mapper: SemanticGraphMapper, k: int, digest: str) -> dict[str, Any] | None:
    """The ``k`` most probable distinct maps (``HypothesesAnswer``), or None before the first node."""
    return mapper.belief().hypotheses_document(k, input_digest=digest) if mapper.nodes else None


def where_view(mapper: SemanticGraphMapper, label: str) -> dict[str, Any] | None:
    """Where is ``label`` over all particles, with the ML particle's ranking as ``regions``; None when no particle
    knows the label; ``{}`` before the first node."""
    if not mapper.nodes:
        return {}
    belief = mapper.belief()
    return belief.where(label).to_dict() if belief.known(label) else None


def vocabulary_view(mapper: SemanticGraphMapper) -> list[str]:
    """Every label some particle knows."""
    return mapper.belief().vocabulary()


def region_view(mapper: SemanticGraphMapper) -> dict[str, Any] | None:
    """The robot's region (the newest node's) as a distribution over all particles, or None before the first node."""
    if not mapper.nodes:
        return None
    belief = mapper.belief()
    return {"node": belief.n_nodes - 1, "regions": belief.region_distribution()}


def _place_name(place: dict[str, Any]) -> str:
    if place.get("region") is not None:
        return f"R{place['region']}"
    nodes = place["nodes"]
    return f"the region of nodes {nodes[0]}-{nodes[-1]}" if len(nodes) > 1 else f"the region of node {nodes[0]}"


def where_sentence(answer: dict[str, Any], particles: int) -> str:
    """One sentence for a person; it says so when no utterance named the label."""
    label, places = answer["label"], answer["places"]
    over = f"over all {particles} particles" if particles > 1 else "over the one particle"
    if not places:
        return f'No place is mapped yet, so nothing is known about "{label}".'
    best = places[0]
    if not answer["evidence"]:
        return (f'No evidence for "{label}": no utterance has named it. Room appearance alone puts it most likely '
                f"in {_place_name(best)} (p = {best['p']:.2f}, {over}).")  # fmt: skip
    text = f'"{label}" is most likely {_place_name(best)} (p = {best["p"]:.2f}, {over})'
    if len(places) > 1:
        text += f"; next {_place_name(places[1])} (p = {places[1]['p']:.2f})"
    return text + "."


def region_sentence(dist: dict[str, Any], particles: int) -> str:
    regions = dist["regions"]
    if not regions:
        return "No place is mapped yet."
    best = regions[0]
    text = f"You are in {_place_name(best)} (p = {best['p']:.2f}), most likely a {best['top_category'].replace('_', ' ')}"
    if len(regions) > 1:
        text += f"; else {_place_name(regions[1])} (p = {regions[1]['p']:.2f})"
    return text + "."
