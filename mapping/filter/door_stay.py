"""The node past a room's door rejoins the place the room was entered from (``regions.door_stay_rejoin``; beyond
the paper).

The door-stay cut (:func:`mapping.filter.regions.door_stay_cut`) splits the current region's older nodes off at
every doorway the robot goes through and leaves the newest node alone in the current region. Going into a room,
that gives the room the current region; coming back out, it gives the room its own region, but the node past the
door starts a region of its own too, so a corridor the robot leaves for a room and comes back to is cut at every
room it visits, and §IV-A.3's merges, which need a scan-matched revisit edge, join few of the pieces again. When
the robot comes back out into the place it went in from, the newest node sees that place's nodes just before the
entry (it stands beside them, on their side of the door); it then joins their region, which becomes the current
region again, and the room keeps the region the cut gave it. Deviation from §IV-A.3 (a merge follows a
scan-matched region edge): this merge is read off the path through the doorway and the co-visibility of the nodes
either side of the room (docs/semantic-graph.md "Door-stay rejoin"; the measurements are in the issue-19 notes).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mapping.config import SemmapConfig
from mapping.filter.doorways import back_through
from mapping.trace import RegionsMerged, Trace

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.filter.shared_evidence import SharedEvidence


def rejoin_entered_from(
    p: Particle, region: int, created: int, *, config: SemmapConfig, evidence: SharedEvidence, trace: Trace
) -> int | None:
    """After a door-stay cut moved the older nodes of ``region`` into ``created`` (``region`` keeps the newest node
    alone), the region the robot entered ``created`` from (the region of the node before ``created``'s first)
    absorbs ``region`` when ``created`` was entered through a doorway (the stretch into its first node narrower
    than ``doorways.width``), the robot came back out by the same door (the stretches into ``created``'s first node
    and into the newest: :func:`mapping.filter.doorways.back_through` within ``regions.excursion_door_distance``,
    as :meth:`mapping.filter.doorways.Passages.excursions` reads a room left by the door it was entered by) and the
    newest node's mean similarity to that region's ``regions.door_stay_reach`` newest nodes before the entry is at
    least ``regions.door_stay_rejoin``. Returns the region the newest node is in afterwards when it
    moved, else None. Emits a ``RegionsMerged`` (``test="door_stay_rejoin"``) before the merge."""
    threshold = config.regions.door_stay_rejoin
    assert threshold is not None
    topo = p.topology
    first = topo.members[created][0]
    if first == 0:
        return None
    entered_from = topo.region_of[first - 1]
    if entered_from in (created, region):
        return None
    newest = topo.members[region][-1]
    if evidence.similarity.passages.passage(first - 1) >= config.doorways.width:
        return None  # ``created`` was not entered through a doorway
    if not back_through(p.est[:, :2], first - 1, newest - 1, door_distance=config.regions.excursion_door_distance):
        return None  # out by another door, or on through a door facing the one it went in by
    before = [n for n in reversed(topo.members[entered_from]) if n < first][: config.regions.door_stay_reach]
    if not before:
        return None
    seen = float(np.mean([evidence.similarity.overlap(n, newest, p.est) for n in before]))
    if seen < threshold:
        return None
    if trace:
        trace.emit(RegionsMerged(particle=p.id, keep=entered_from, absorb=region, test="door_stay_rejoin"))
    topo.merge(entered_from, region)
    p.semantics.merge(entered_from, region)
    p.merges += 1
    return entered_from
