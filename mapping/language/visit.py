"""Where an egocentric label goes when the named room's nodes are split between regions (``egocentric_visit_m``).

Not in the paper (issue 19 item 4; docs/language.md, "The visit an egocentric label is about"). ICRA 2014 §IV-C.2
puts "this is the office" on the region of the node where it was said. When the words come while the room's nodes
are still part of the region the robot walked in with (the corridor's: a room is cut off only after the robot has
left it, eq. 6), a later bisection can move the room's other nodes into a region of their own and leave the label
on the corridor's side. With ``egocentric_visit_m`` > 0 the label is about the robot's visit: the run of
consecutive nodes around the node where it was said, within that many metres of path, that the classifier calls
the same kind of place. Each region holding n_r of those n nodes gets one factor of ρ n_r / n on its visit node
nearest the one where it was said; when every visit node shares one region this is the paper's single factor of ρ
on that node. The mapper grounds the tour's egocentric utterances once more on the final map
(:meth:`mapping.language.grounding.Narration.reground`), so the shares follow the final segmentation.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from mapping.filter.particle import Particle


def visit_nodes(p: Particle, node: int, window_m: float) -> list[int]:
    """The consecutive nodes around ``node`` (both ways along the path, within ``window_m`` metres of path) whose
    classifier outputs have the same most likely kind of place as ``node``'s; ``[node]`` when the particle's layer
    keeps no per-node appearance."""
    evidence = p.semantics.node_evidence
    if evidence is None:
        return [node]

    def kind(i: int) -> int:
        return int(np.argmax(evidence(i)))

    here, n = kind(node), len(p.topology.region_of)
    out = [node]
    for step in (-1, 1):
        path, i = 0.0, node
        while 0 <= i + step < n:
            j = i + step
            path += float(np.linalg.norm(p.est[j, :2] - p.est[i, :2]))
            if path > window_m or kind(j) != here:
                break
            out.append(j)
            i = j
    return sorted(out)


def visit_anchors(p: Particle, node: int, rho: float, window_m: float, *, floor: float) -> list[tuple[int, float]]:
    """(anchor node, P(Φ = 1)) per region holding nodes of the visit around ``node``: ρ times the region's share of
    the visit's nodes, on its visit node nearest ``node`` (``node`` itself in its own region); shares below
    ``floor`` are not attached."""
    nodes = visit_nodes(p, node, window_m)
    region_of = p.topology.region_of
    by_region: dict[int, list[int]] = defaultdict(list)
    for i in nodes:
        by_region[region_of[i]].append(i)
    out = []
    for members in sorted(by_region.values(), key=lambda m: (node not in m, min(abs(i - node) for i in m))):
        anchor = node if node in members else min(members, key=lambda i: (abs(i - node), i))
        share = rho if len(members) == len(nodes) else rho * len(members) / len(nodes)  # one region: exactly ρ
        if share >= floor:
            out.append((anchor, share))
    return out
