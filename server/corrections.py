"""Corrections at the edge (issue 20 item 4): the request and answer models of ``/api/sessions/{id}/corrections`` and
the view that turns the regions a person names (the ML particle's, as drawn) into the node sets the stored
:class:`~mapping.events.CorrectionEvent` holds (mapping.corrections: the same meaning in every particle and on replay).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from mapping.corrections import correction_fields
from mapping.events import CorrectionEvent
from mapping.io.limits import MAX_UTTERANCE_CHARS
from mapping.uncertainty import ParticleBelief


class CorrectionIn(BaseModel):
    """``{"kind": "rename", "region": 3, "label": "kitchen"}``, ``{"kind": "merge", "regions": [3, 5]}``,
    ``{"kind": "split", "region": 3, "at_node": 41}``, ``{"kind": "not_same", "regions": [3, 5]}`` or ``{"kind":
    "not_label", "region": 3, "label": "kitchen"}`` ("this is not the kitchen"); region ids are
    the ML particle's (``GET …/regions``) when the correction is posted."""

    model_config = ConfigDict(extra="forbid")

    kind: Literal["rename", "not_label", "merge", "split", "not_same"]
    region: int | None = Field(None, description="rename, split: the region")
    regions: list[int] | None = Field(None, description="merge, not_same: the two regions")
    label: str | None = Field(None, min_length=1, max_length=MAX_UTTERANCE_CHARS,
                              description="rename: its label; not_label: the label it is not")
    at_node: int | None = Field(None, description="split: the first node of the second room (a node of the region)")


class CorrectionOut(BaseModel):
    index: int = Field(description="its index among the session's corrections, from 0 (DELETE …/corrections/{index})")
    seq: int | None = Field(None, description="the stored record's sequence number (in the answer to a POST or DELETE)")
    t: float
    kind: str
    regions: list[int] = Field(description="the region ids the correction named (the ML particle's then)")
    nodes: list[list[int]] = Field(description="the anchors: node sets it holds in every particle")
    label: str | None = None
    at_node: int | None = None
    withdrawn: bool = False
    message: str = ""


def _needs(body: CorrectionIn) -> str | None:
    """The first field missing or not allowed for the body's kind, as ``field: reason``."""
    one = body.kind in ("rename", "not_label", "split")
    labelled = body.kind in ("rename", "not_label")
    if one and body.region is None:
        return f"region: required for a {body.kind}"
    if not one and (body.regions is None or len(body.regions) != 2):
        return f"regions: a {body.kind} names two regions"
    if not one and body.regions[0] == body.regions[1]:  # type: ignore[index]
        return f"regions: names region {body.regions[0]} twice"  # type: ignore[index]
    if labelled != (body.label is not None):
        return f"label: {'required' if labelled else 'not allowed'} for a {body.kind}"
    if (body.kind == "split") != (body.at_node is not None):
        return f"at_node: {'required' if body.kind == 'split' else 'not allowed'} for a {body.kind}"
    if one and body.regions is not None:
        return f"regions: not allowed for a {body.kind} (it names one region)"
    if not one and body.region is not None:
        return f"region: not allowed for a {body.kind} (it names two regions)"
    return None


def correction_anchors(belief: ParticleBelief, body: dict[str, Any]) -> dict[str, Any] | None:
    """The stored event's fields for ``body`` (a :class:`CorrectionIn`): the named regions of the ML particle as node
    sets, the label resolved; ``{"error": "field: reason"}`` when it cannot be made; None before the first node."""
    req = CorrectionIn.model_validate(body)
    if not belief.n_nodes:
        return None
    missing = _needs(req)
    if missing:
        return {"error": missing}
    named = [req.region] if req.region is not None else list(req.regions or [])
    return correction_fields(belief, req.kind, named, label=req.label, at_node=req.at_node)


correction_anchors.reads = "belief"  # type: ignore[attr-defined]


def correction_rows(events: list[CorrectionEvent], withdrawn: set[int]) -> list[CorrectionOut]:
    return [CorrectionOut(index=i, t=e.t, kind=e.kind, regions=list(e.regions), nodes=[list(s) for s in e.nodes],
                          label=e.label, at_node=e.at_node, withdrawn=i in withdrawn)
            for i, e in enumerate(events)]  # fmt: skip


def correction_sentence(row: CorrectionOut, *, undo: bool = False) -> str:
    """The reply in words."""
    named = " and ".join(f"region {r}" for r in row.regions)
    what = {
        "rename": f"{named} is the {row.label}",
        "not_label": f"{named} is not the {row.label}",
        "merge": f"{named} are one room",
        "split": f"{named} is two rooms, the second from node {row.at_node}",
        "not_same": f"{named} are not the same place",
    }[row.kind]
    return f"Undone: {what} no longer holds." if undo else f"Noted for every particle: {what}."
