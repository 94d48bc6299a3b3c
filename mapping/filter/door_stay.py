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
from mapping.filter.peeks import split_off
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
    if mean_similarity(p, before, newest, evidence=evidence) < threshold:
        return None
    _join(p, entered_from, region, test="door_stay_rejoin", trace=trace)
    return entered_from


def mean_similarity(p: Particle, nodes: list[int], node: int, *, evidence: SharedEvidence) -> float:
    """``node``'s mean laser similarity (eq. 5) to ``nodes`` at ``p``'s estimates."""
    return float(np.mean([evidence.similarity.overlap(n, node, p.est) for n in nodes]))


def _join(p: Particle, keep: int, absorb: int, *, test: str, trace: Trace) -> None:
    """Merge region ``absorb`` into ``keep`` (topology and semantics) and count it, traced before the merge so
    observers see both regions."""
    if trace:
        trace.emit(RegionsMerged(particle=p.id, keep=keep, absorb=absorb, test=test))
    p.topology.merge(keep, absorb)
    p.semantics.merge(keep, absorb)
    p.merges += 1


def seen_from_behind(p: Particle, node: int, older: list[int], *, config: SemmapConfig, evidence: SharedEvidence) -> float:
    """The door-stay cut's ``r`` (:func:`mapping.filter.regions.door_stay_cut`) of ``node``, just past a doorway:
    its mean similarity to the ``regions.door_stay_reach`` newest of the nodes ``older`` that stand farther than
    ``regions.excursion_door_distance`` from the door (the midpoint of the door's stretch and ``node``); 0 when
    there are none."""
    behind = behind_door(p, node, older, config=config, evidence=evidence)
    return mean_similarity(p, behind, node, evidence=evidence) if behind else 0.0


def behind_door(p: Particle, node: int, older: list[int], *, config: SemmapConfig, evidence: SharedEvidence) -> list[int]:
    """The ``regions.door_stay_reach`` newest of the nodes ``older`` that stand farther than
    ``regions.excursion_door_distance`` from the door ``node`` lies just past (the midpoint of the door's stretch and
    ``node``), the nodes :func:`seen_from_behind` reads."""
    cfg = config.regions
    passages = evidence.similarity.passages
    first = node - 1 if passages.passage(node - 2) >= config.doorways.width else node - 2  # the door's stretch
    door = 0.5 * (p.est[first, :2] + p.est[node, :2])
    return [n for n in sorted(older, reverse=True)
            if float(np.hypot(*(p.est[n, :2] - door))) > cfg.excursion_door_distance][: cfg.door_stay_reach]


def back_from_peek(p: Particle, newest: int, *, config: SemmapConfig, evidence: SharedEvidence) -> bool:
    """Whether the robot went through a doorway into the node before ``newest``, a place behind the door, and came
    straight back out by the same door: the stretches into and out of ``newest − 1`` are both narrower than
    ``doorways.width`` and go back through one door (:func:`mapping.filter.doorways.back_through` within
    ``regions.excursion_door_distance``; a door two stretches deep that the robot goes on through is passed in one
    direction), and the place it came from does not see it: :func:`seen_from_behind` below
    ``regions.door_stay_rejoin``, the share of nodes by which the rejoin reads that the newest node sees a region (a
    place behind a doorway is not co-visible; the robot turning round where a corridor narrows is seen from along the
    corridor)."""
    peek = newest - 1
    if peek < 1:
        return False
    passages, width = evidence.similarity.passages, config.doorways.width
    if passages.passage(peek - 1) >= width or passages.passage(peek) >= width:
        return False
    if not back_through(p.est[:, :2], peek - 1, peek, door_distance=config.regions.excursion_door_distance):
        return False
    topo = p.topology
    older = [n for n in topo.members[topo.region_of[peek - 1]] if n < peek]
    threshold = config.regions.door_stay_rejoin
    assert threshold is not None
    return seen_from_behind(p, peek, older, config=config, evidence=evidence) < threshold


def rejoin_after_peek(
    p: Particle, region: int, *, config: SemmapConfig, evidence: SharedEvidence, trace: Trace
) -> int | None:
    """The rejoin for a room of one node (``regions.door_stay_peek`` with ``regions.door_stay_rejoin``; beyond the
    paper). The door-stay cut at a node just past a doorway split the region the robot came from off and left that
    node (``peek``) alone in ``region``; the robot turned round there and the newest node is already back out by the
    same door (:func:`back_from_peek`). :func:`rejoin_entered_from` never reads this case, as the room's side is one
    node, a side the door-stay cut does not split off (``min_nodes``), so the newest node would stay with the node it
    peeked into and the place it came from would stay cut at the door (a hall cut at the mouth of a dead-end
    corridor the robot drove one node into; docs/semantic-graph.md "Door-stay peek"). When ``region``
    holds ``peek`` and the newest node only and the newest node's mean similarity to the
    ``regions.door_stay_reach`` newest nodes before ``peek`` of the region ``peek`` was entered from is at least
    ``regions.door_stay_rejoin``, the newest node moves to that region (the current region again) and ``peek`` keeps
    ``region`` alone. Returns the region the newest node is in afterwards, or None when nothing moved. Traced as an
    accepted ``BisectionProposed`` of probability 1 (the newest node split off ``region``) and a ``RegionsMerged``
    (``test="door_stay_peek"``)."""
    threshold = config.regions.door_stay_rejoin
    assert threshold is not None
    topo = p.topology
    nodes = topo.members[region]
    if len(nodes) != 2 or nodes[1] != nodes[0] + 1 or nodes[0] == 0:
        return None
    peek, newest = nodes
    entered_from = topo.region_of[peek - 1]
    if entered_from == region:
        return None
    before = [n for n in reversed(topo.members[entered_from]) if n < peek][: config.regions.door_stay_reach]
    if mean_similarity(p, before, newest, evidence=evidence) < threshold:
        return None
    moved = split_off(p, [newest], trace=trace)
    _join(p, entered_from, moved, test="door_stay_peek", trace=trace)
    borrow = p.semantics.borrow if config.regions.door_stay_peek_borrow else None
    if borrow is not None:  # regions.door_stay_peek_borrow: the peeked node reads its beliefs with the place it
        borrow(region, entered_from)  # opens off (mapping/semantics/borrowed_belief.py)
    return entered_from
