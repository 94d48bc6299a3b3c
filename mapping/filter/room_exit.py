"""The door-stay cut on the way out of a room whose way in it refused (``regions.door_stay_exit_room``; beyond the
paper).

The door-stay cut (:func:`mapping.filter.regions.door_stay_cut`) is drawn at the node past every doorway and moves all
the current region's older nodes into R_i. Going into a room, the draw at the first node inside decides whether the
place the robot came from is cut off at the door; its ``r`` is that node's similarity to the place behind it, which it
sees through the door, so it is not small beside a corridor and the draw often refuses. When that draw refuses, the
room's nodes are appended to the place's region, and the draw on the way out, at the first node past the room's door,
can only move the place and the room together into R_i: the room never gets a region (on the varied test bed, small
offices and lobbies in the corridor's region; issue-19 notes, Session 22 seg22). With the option, when the newest node
ends a short excursion of the current region (the robot went into it through a doorway and came back out by the same
door, :meth:`mapping.filter.doorways.Passages.excursions`) that does not start the region, the cut drawn at the newest
node moves the excursion's nodes only, and its ``r`` is read off them: the cut the way in should have made, drawn on the
way out. The same single draw decides it, so the random stream of the later draws is the one without the option; the
newest node stays with the place it came back into."""

from __future__ import annotations

from typing import TYPE_CHECKING

from mapping.config import SemmapConfig

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.filter.shared_evidence import SharedEvidence


def room_left_uncut(
    p: Particle, nodes: tuple[int, ...], newest: int, *, config: SemmapConfig, evidence: SharedEvidence
) -> list[int] | None:
    """The nodes of the room the robot has just come back out of, when the door-stay cut on the way in left them in
    the region ``nodes`` (the current region, ``newest`` its newest node): the last excursion of ``nodes``
    (:meth:`Passages.excursions` with ``regions.min_nodes`` to ``regions.excursion_max_nodes`` nodes, doorways
    within ``regions.excursion_door_distance``) when it ends at the node before ``newest`` and the region holds
    nodes older than it; else None."""
    cfg = config.regions
    if len(nodes) < 2 or newest < 2:
        return None
    runs = evidence.similarity.passages.excursions(
        nodes, p.est[:, :2], door_width=config.doorways.width, door_distance=cfg.excursion_door_distance,
        min_nodes=max(cfg.min_nodes, 2), max_nodes=cfg.excursion_max_nodes,
    )  # fmt: skip
    if not runs or runs[-1][-1] + 1 != newest or runs[-1][0] <= min(nodes):
        return None
    return runs[-1]
