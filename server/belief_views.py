"""Reads over all of a session's particles (issue 20): the distinct hypotheses, "where is X" and "which region am I
in" as distributions, and the sentences the chat box shows.

The ``*_view`` functions run in the mapper's host (:meth:`server.live_session.LiveSession.read`); marked
``reads = "belief"``, they get the mapper's :class:`~mapping.uncertainty.ParticleBelief` (its public queries) in place
of the snapshot, and return JSON-ready data. The sentences are made from that data in the web process.
"""

from __future__ import annotations

from typing import Any

from mapping.uncertainty import ParticleBelief


def hypotheses_view(belief: ParticleBelief, k: int, digest: str) -> dict[str, Any] | None:
    """The ``k`` most probable distinct maps (``HypothesesAnswer``), or None before the first node."""
    return belief.hypotheses_document(k, input_digest=digest) if belief.n_nodes else None


def where_view(belief: ParticleBelief, label: str) -> dict[str, Any] | None:
    """Where is ``label`` over all particles, with the ML particle's ranking as ``regions``; None when no particle
    knows the label; ``{}`` before the first node."""
    if not belief.n_nodes:
        return {}
    return belief.where(label).to_dict() if belief.known(label) else None


def vocabulary_view(belief: ParticleBelief) -> list[str]:
    """Every label some particle knows."""
    return belief.vocabulary()


def region_view(belief: ParticleBelief) -> dict[str, Any] | None:
    """The robot's region (the newest node's) as a distribution over all particles, or None before the first node."""
    if not belief.n_nodes:
        return None
    return {"node": belief.n_nodes - 1, "regions": belief.region_distribution()}


def provenance_view(belief: ParticleBelief, region: int) -> dict[str, Any] | None:
    """The factors behind ``region`` of the ML particle with their effects (``RegionProvenance``); ``{"missing":
    reason}`` when there is no such region; None before the first node."""
    if not belief.n_nodes:
        return None
    try:
        return belief.provenance(region)
    except LookupError as exc:
        return {"missing": str(exc.args[0])}


for _view in (hypotheses_view, where_view, vocabulary_view, region_view, provenance_view):
    _view.reads = "belief"  # type: ignore[attr-defined]  # the host passes ParticleBelief, not the snapshot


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
