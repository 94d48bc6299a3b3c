"""Places the robot only peeks into get a region of their own (``regions.peek_regions``; beyond the paper).

A robot that drives through a doorway into a room or a dead-end corridor, stops there for one node and turns
back out through the same doorway leaves one node beyond the door. Eq. 6 can never give that node its region: a
bisection leaving a side smaller than ``regions.min_nodes`` (2) is not proposed, and the node, looking back
through the doorway, sees the place it came from, so its similarity to it is high. Once, at the end of the tour
(:meth:`mapping.semantic_graph.SemanticGraphMapper.finish`, after the hall merges), every such node becomes a
region of its own: a one-node excursion of :meth:`mapping.filter.doorways.Passages.excursions` (the stretch into
it and the stretch out of it are both doorways, narrower than ``doorways.width``, within
``regions.excursion_door_distance`` of each other and passed in opposite directions), flanked by stretches that
are no doorways (the robot came out of a place wider than a door and went back into it: in a cluttered room, where
the robot turns round between furniture, the stretches around it are narrow too) and whose two neighbours see each
other (it came back out into the place it went in from). The run up to the end is the paper's; the split moves no
pose.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mapping.config import SemmapConfig
from mapping.trace import BisectionProposed, Trace

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.filter.shared_evidence import SharedEvidence

_SEEN = 1e-12  # a similarity above this: the two nodes see each other


def peek_nodes(p: Particle, *, config: SemmapConfig, evidence: SharedEvidence) -> list[int]:
    """The nodes of ``p`` the robot only peeked into (module docstring) that share their region with other
    nodes, oldest first."""
    passages = evidence.similarity.passages
    out: list[int] = []
    for members in p.topology.members.values():
        if len(members) < 2:
            continue
        runs = passages.excursions(
            members, p.est[:, :2], door_width=config.doorways.width,
            door_distance=config.regions.excursion_door_distance, min_nodes=1, max_nodes=1,
        )  # fmt: skip
        for (n,) in runs:
            flanked = min(passages.passage(n - 2), passages.passage(n + 1)) >= config.doorways.width
            if flanked and evidence.similarity.overlap(n - 1, n + 1, p.est) > _SEEN:
                out.append(n)
    return sorted(out)


def split_peeks(p: Particle, *, config: SemmapConfig, evidence: SharedEvidence, trace: Trace) -> list[int]:
    """Give every node of :func:`peek_nodes` a region of its own (its categories recomputed from its own
    messages, as a bisection does); each split is traced as an accepted ``BisectionProposed`` of probability 1.
    Returns the new regions."""
    return [split_off(p, [n], trace=trace) for n in peek_nodes(p, config=config, evidence=evidence)]


def split_off(p: Particle, nodes: list[int], *, trace: Trace) -> int:
    """Move ``nodes`` (all of one region, not all of it) to a new region of ``p``, its categories recomputed from
    its own messages as a bisection does; traced as an accepted ``BisectionProposed`` of probability 1. Returns
    the new region."""
    region = p.topology.region_of[nodes[0]]
    members = tuple(p.topology.members[region])
    new = p.topology.split(region, nodes)
    p.semantics.split(region, new, nodes)
    if trace:
        trace.emit(BisectionProposed(
            particle=p.id, region=region, members=members, moved=tuple(nodes), ncut=0.0, probability=1.0,
            outcome="accepted", created=new,
        ))  # fmt: skip
    return new
