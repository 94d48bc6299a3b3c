"""Appearance proposals already refused are not proposed again (``place_recognition.remember_refusals``; issue 18's
speed clause).

Scan Context (:mod:`mapping.filter.place_recognition`) proposes the same pair of nodes — a node of R_i and the older
node it looks like — round after round: every particle's round from the regions holding them, and every
``edges.current_proposals_every`` nodes while R_i grows. Each time the pair costs a region match over the 4 m window
and, when the match converges, the submap verdict (:mod:`mapping.filter.place_verification`). With this option a
refused pair is remembered, for every particle, and left out of later appearance proposals (the spatial
prior, eq. 7-11, still proposes the region): with ``"verdict"`` a pair whose match converged and failed the place
submap tests, with ``"any"`` also a pair whose match did not converge. A refusal is remembered only once both nodes'
submaps are whole (``closures.submap_nodes`` nodes recorded past the newer node): before that the verdict can change
as the submaps grow (the verdict cache keys on the node count for the same reason).

Deviation from the ICRA 2014 paper (docs/semantic-graph.md, "Place recognition"): the paper has no appearance
proposals. The verdict depends on the match pose and a match on the particle's region clouds, so a pair refused
for one particle is also left out for another whose match could have passed: this trades such closures for speed.
A region a remembered pair no longer proposes goes back to the spatial prior, whose matches and closures then cost
what the appearance ones saved (benchmarks/results/notes/issue18-loops.md, session 22, cap22).
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class RefusedPlaces:
    """The (current node, older node) pairs of refused appearance proposals, shared by every particle."""

    pairs: set[tuple[int, int]] = field(default_factory=set)

    def refuse(self, cur_node: int, ref_node: int, *, nodes: int, submap_nodes: int) -> None:
        """Remember the refusal of ``cur_node`` looking like ``ref_node`` when ``nodes`` nodes are recorded, if both
        submaps (``submap_nodes`` either side) are whole by then."""
        if max(cur_node, ref_node) + submap_nodes <= nodes - 1:
            self.pairs.add((cur_node, ref_node))

    def __contains__(self, pair: object) -> bool:
        return pair in self.pairs
