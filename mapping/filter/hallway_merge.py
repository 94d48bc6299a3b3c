"""``merge.hallway_gap``: a step-1c merge of a region the semantic layer calls a hallway with one it calls a room is
refused (beyond the paper).

§IV-A.3 merges R_i into a region connected to it by an accepted edge when a share of the smaller region's laser
points lies near the larger's after the scan match (:func:`mapping.filter.merge.explains`). A corridor's cloud holds
what its nodes saw through every open door along it, so an office the robot has just entered is explained by it, and
a revisit edge between the office and the corridor merges the office into the corridor: its nodes then take the
corridor's category (the real Freiburg 079 scans, office R13 at every filter seed: the issue-19 notes, Sessions 21
fr079seg and 23 cat23). The semantic layer has already told the two apart. Of its categories, hallway is the one a
laser scan's look tells from the rest across buildings (a model trained on neither Freiburg building reads their real
corridors as hallway almost always; the room categories among themselves far less, which is why
:data:`mapping.semantics.factor_graph.UNBOUNDED_CATEGORIES` keeps the hallway's ratios alone), so the rule reads only
P(C_r = hallway): with ``hallway_gap`` set, a step-1c merge (``accepted_edge`` or ``adjacent``) of two regions of at
least two nodes each is not made when |P_a(hallway) − P_b(hallway)| ≥ ``hallway_gap`` (eq. 4's marginals of C_r,
each region with its own factors). Pieces of one corridor (both near 1) and pieces of one room (both near 0, however
their belief spreads over the room categories) differ little; a corridor and a room by most of the range. A region
of one node (one scan's look) is not gated, nor are the door-stay rejoin and the end-of-tour merges. Deviation from
§IV-A.3 (docs/semantic-graph.md "A merge needs the two regions to agree on hallway").

With ``merge.hallway_gap_covisible`` also set, the laser's disagreement alone does not refuse the merge: the geometry
must disagree too. The merge is refused only when, besides the hallway gap, the co-visible share of the two regions'
nodes (:func:`mapping.filter.merge_covisibility.region_covisibility`, the ``merge.edge_covisible`` measure
c(A, B) = mean similarity across / mean within the less coherent region) is below ``hallway_gap_covisible``. Pieces
of one corridor that the laser reads as room see the rest of the corridor along it; an office entered through its
door sees the corridor only through the door. A priori value: the share at which eq. 6 would accept the cut
between the two regions with P = 1/2. With P = 1/(1 + α·Nc³), P = 1/2 at Nc* = α^(-1/3); for two regions of equal
size and within-similarity w with cross-similarity s = c·w, Nc = 2c/(1 + c), so c* = Nc*/(2 − Nc*) (α = 100,
``regions.alpha``: Nc* = 0.215, c* = 0.12). Below it eq. 6's own similarity would more likely than not keep the
two apart.

With ``merge.hallway_gap_places`` also set, the region of the two that the laser calls less of a hallway is judged
per side of its best normalised cut (:func:`place_refused`). A region can hold two places, a stretch of corridor and
the office entered from it, or two offices joined through their door, when eq. 6's draw refused the cut between them
or a merge joined them. Its belief is then a blend (P(hallway) between a room's and a corridor's, possibly within
the gap of the corridor's) and its co-visible share is that of the place that sees the other region best, or
inflated by its own low within-similarity (c divides by the less coherent region's), so the office rides into the
corridor with it. Each side of the region's best bisection (eq. 5's similarity, the cut eq. 6 weighs; sides of at
least two nodes) is read as a region of its own: P(hallway) from its own nodes' factors (the layer split on a copy)
and its co-visible share against the other region, and the merge is refused when some side conflicts on hallway
with the other region and does not see it. No new threshold: a side is kept out by the same gap and the same
eq.-6 share c* as a whole region. The sides of a region that is one place each see what the whole sees; a region
of fewer than four nodes is not split.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

from mapping.filter.merge_covisibility import places, region_covisibility
from mapping.semantic_layer import SemanticLayer

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.filter.shared_evidence import SharedEvidence

HALLWAY = "hallway"


def hallway_belief(layer: SemanticLayer, region: int) -> float:
    """P(C_r = hallway) of ``region`` (0 when the layer has no hallway category)."""
    cats = list(layer.categories)
    if HALLWAY not in cats:
        return 0.0
    return float(layer.category_distribution(region)[cats.index(HALLWAY)])


def hallway_conflict(layer: SemanticLayer, a: int, b: int, *, sizes: tuple[int, int], gap: float) -> bool:
    """Whether regions ``a`` and ``b`` (of ``sizes`` nodes) disagree on being a hallway: both hold at least two nodes
    and their P(C_r = hallway) differ by at least ``gap``."""
    if min(sizes) < 2:
        return False
    return abs(hallway_belief(layer, a) - hallway_belief(layer, b)) >= gap


def hallway_refused(layer: SemanticLayer, a: int, b: int, *, sizes: tuple[int, int], gap: float,
                    covisible: float | None = None, share: Callable[[], float | None] | None = None) -> bool:
    """Whether ``merge.hallway_gap`` refuses a step-1c merge of ``a`` and ``b``: they conflict on hallway
    (:func:`hallway_conflict`) and, when ``covisible`` is set, their co-visible share (``share()``, read only on a
    conflict; None for a region of one node) is below it as well (module docstring)."""
    if not hallway_conflict(layer, a, b, sizes=sizes, gap=gap):
        return False
    if covisible is None:
        return True
    if share is None:
        raise ValueError("hallway_gap_covisible needs the regions' co-visible share")
    c = share()
    return c is not None and c < covisible


def place_refused(p: Particle, layer: SemanticLayer, members: Mapping[int, list[int]], keep: int, absorb: int, *,
                  gap: float, covisible: float, evidence: SharedEvidence) -> bool:
    """Whether ``merge.hallway_gap`` with ``hallway_gap_covisible`` and ``hallway_gap_places`` refuses the step-1c
    merge of regions ``keep`` and ``absorb`` (``members``: region -> nodes; ``layer``: their semantic layer; the
    similarity at ``p``'s estimates) (module docstring): the region of lower P(hallway) is split at its best
    normalised cut (:func:`places`), and the merge is refused when a side's own P(hallway) differs from the other
    region's by at least ``gap`` and its co-visible share with the other region is below ``covisible``."""
    room, hall = sorted((keep, absorb), key=lambda r: (hallway_belief(layer, r), r))
    if min(len(members[room]), len(members[hall])) < 2:
        return False
    parts = places(p, members[room], evidence=evidence)
    beliefs = [hallway_belief(layer, room)]
    if len(parts) > 1:  # each side's belief from its own nodes' factors, on a copy of the layer
        trial = layer.copy()
        side = max(members) + 1
        trial.split(room, side, parts[1])
        beliefs = [hallway_belief(trial, room), hallway_belief(trial, side)]
    h = hallway_belief(layer, hall)
    for nodes, belief in zip(parts, beliefs, strict=True):
        if abs(belief - h) < gap:
            continue
        share = region_covisibility(p, nodes, members[hall], evidence=evidence)
        if share is not None and share < covisible:
            return True
    return False
