"""Particles tied for the most likely take the map most of them hold (``particles.ml_ties_shared_map``; beyond the
paper).

Copies made by resampling carry one weight until their maps diverge, and the end-of-tour rounds
(:meth:`mapping.semantic_graph.SemanticGraphMapper.finish`) change maps without changing weights (eq. 7a's draws of
the finish round are made per particle, and no later node weighs what they did). So at the end several particles
often tie on the highest cumulative log-weight, each with its own finish-round draws, and the exported particle is
the lowest id of them (the map contract), whichever draws it made: most of the tied copies may have drawn an edge
and merged two pieces of a hall, and the lowest id be one that did not (the real Freiburg 101 scans with
``regions.door_stay_peek``; benchmarks/results/notes/issue19-openplan.md, peekseg). A segmentation's weight is the
sum of its particles' weights (the mixture of eq. 3), so among tied particles the map most of them hold is the most
probable one. Once, after the finish rounds and before the last resampling, every tied particle holding another map
is replaced by a copy of the lowest id of those holding that one (the copy keeps its slot's id; a resampling that
draws the map more often). With no tie, or when the tied ones agree, nothing changes. Deviation from Algorithm 1
(the particles are changed only by their own steps and by resampling by weight): docs/semantic-graph-core.md "Tied
particles at the end".
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mapping.filter.particle import Particle

MapKey = tuple[tuple[tuple[int, ...], ...], tuple[tuple[int, int], ...]]


def map_key(p: Particle) -> MapKey:
    """``p``'s segmentation and region graph, independent of region ids: its regions as sorted node tuples and its
    region edges as pairs of their first nodes."""
    topo = p.topology
    first = {r: min(nodes) for r, nodes in topo.members.items()}
    regions = tuple(sorted(tuple(sorted(nodes)) for nodes in topo.members.values()))
    edges = tuple(sorted((min(first[a], first[b]), max(first[a], first[b])) for a, b in topo.adjacency()))
    return regions, edges


def adopt_tied_majority(particles: Sequence[Particle], *, share_poses: bool) -> list[Particle]:
    """``particles`` with every one tied for the highest cumulative log-weight that holds another map than the one
    most of the tied hold (ties between maps: the map of the lowest id) replaced by a copy of that map's lowest-id
    particle, in its slot and with its id."""
    out = list(particles)
    best = max(p.cumulative for p in out)
    tied = sorted((p for p in out if p.cumulative == best), key=lambda p: p.id)
    if len(tied) < 2:
        return out
    groups: dict[MapKey, list[Particle]] = defaultdict(list)
    for p in tied:
        groups[map_key(p)].append(p)
    if len(groups) == 1:
        return out
    source = max(groups.values(), key=lambda g: (len(g), -g[0].id))[0]
    keep = map_key(source)
    for slot, p in enumerate(out):
        if p.cumulative == best and map_key(p) != keep:
            out[slot] = source.copy(new_id=p.id, share_poses=share_poses)
    return out
