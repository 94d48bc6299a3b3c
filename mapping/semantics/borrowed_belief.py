"""A one-node region behind a door reads its categories as part of the place it was entered from
(``regions.door_stay_peek_borrow``; beyond the paper).

With ``regions.door_stay_peek`` a node the robot peeked into through a doorway (a dead-end corridor it drove one node
into, turned round in and left) keeps a region of its own, the place it came from staying one region
(:func:`mapping.filter.door_stay.rejoin_after_peek`). That region's categories then come from one scan, taken
facing the dead end at the door: the built-in laser classifier gives it a nearly flat output, where the place it
opens off has the evidence of every node along it. Here such a region *borrows* the lender's evidence: its
(C_r, Λ_r) beliefs are those the factor graph gives the union of its node and the lender region (the two
regions' factor sums combined, as :meth:`FactorGraphSemantics.merge` combines them), while it holds its one node
and the lender exists. Its own messages still count, once. The borrowing ends when the region gains or merges
nodes (its own evidence is then a region's), and follows the lender through merges. Deviation from §III (one
region, one C_r fed by its own nodes' factors only): docs/semantic-layer.md "Borrowed beliefs".
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mapping.semantics.factor_graph import FactorGraphSemantics, FloatArray


def after_merge(borrow: dict[int, int], keep: int, absorb: int) -> dict[int, int]:
    """The borrow table (borrower region → lender region) after ``absorb`` merged into ``keep``: a borrower that
    takes part in the merge stops borrowing (it holds more than its one node, or is gone); a lender absorbed is
    ``keep`` from now on."""
    out: dict[int, int] = {}
    for region, lender in borrow.items():
        if region in (keep, absorb):
            continue
        lender = keep if lender == absorb else lender
        if lender != region:
            out[region] = lender
    return out


def borrowed_belief(layer: FactorGraphSemantics, region: int, lender: int) -> tuple[FloatArray, FloatArray]:
    """(P(C_r | ·), P(Λ_r | ·)) of ``region`` read together with ``lender``: the beliefs the layer would give the
    two regions merged (computed on a copy; ``layer`` is not changed)."""
    view = layer.copy()
    view.end_borrowing()
    view.merge(lender, region)
    return view.beliefs(lender)
