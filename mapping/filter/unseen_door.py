"""The door-stay cut's ``r`` at a "door" with nothing behind it (``regions.door_stay_unseen``; beyond the paper).

The door-stay cut (:func:`mapping.filter.regions.door_stay_cut`) reads ``r`` off the region's older nodes that stand
farther than ``regions.excursion_door_distance`` from the door, as nodes next to a doorway see through it. When none
stands that far, :func:`mapping.filter.door_stay.seen_from_behind` gives ``r = 0`` and the cut is certain. On the real
Freiburg 079 scans most such cuts are at gaps between furniture inside a room the robot has just entered or turned in:
the passage is narrower than ``doorways.width``, but the region behind it is the few nodes the robot has just made
beside the gap, so the room is cut in pieces that no merge joins again (issue-19 notes, Session 21 fr079seg and
doorgap). With ``door_stay_unseen`` the absence of evidence behind the door no longer makes the cut certain:
``"spectral"`` draws no door-stay cut there (eq. 6's spectral cut decides, as without ``door_stay_alpha``), ``"near"``
reads ``r`` off the region's ``door_stay_reach`` newest older nodes at any distance (docs/semantic-graph.md
"Door-stay cut with nothing behind the door").
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mapping.config import SemmapConfig
from mapping.filter.door_stay import behind_door, mean_similarity

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.filter.shared_evidence import SharedEvidence


def door_stay_ratio(
    p: Particle, node: int, older: list[int], *, config: SemmapConfig, evidence: SharedEvidence
) -> float | None:
    """The door-stay cut's ``r`` for ``node`` just past a doorway and the region's older nodes ``older``: the mean
    similarity to :func:`mapping.filter.door_stay.behind_door`'s nodes when there are any; otherwise by
    ``regions.door_stay_unseen``: ``"none"`` 0.0, ``"spectral"`` None (no door-stay cut is drawn), ``"near"`` the
    mean similarity to the ``regions.door_stay_reach`` newest of ``older``."""
    behind = behind_door(p, node, older, config=config, evidence=evidence)
    if behind:
        return mean_similarity(p, behind, node, evidence=evidence)
    mode = config.regions.door_stay_unseen
    if mode == "none":
        return 0.0
    if mode == "spectral":
        return None
    near = sorted(older, reverse=True)[: config.regions.door_stay_reach]
    return mean_similarity(p, near, node, evidence=evidence)
