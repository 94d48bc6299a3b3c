"""The labelled appearance bound on the hallway too, in a region whose looks are one place's
(``semantics.labelled_hallway_looks``; a deviation from ICRA 2014 §IV-C, docs/semantic-layer.md "Labelled appearance
bound on one place's hallway look").

``semantics.labelled_appearance_ratio`` R clips a labelled region's appearance factor among the room categories and
leaves the hallway's entry as fitted, because room labels land on corridor regions (a room's node the segmentation
put there) and bounding the hallway there flips corridors. A room the classifiers read as a corridor (office_g's
lab: every node's scans read "hallway", P(A = hallway | lab) = 0.0195 in the table fitted on generated floors, so
the region's factor says ≈ 51× hallway : lab against one heard "lab", ≈ 11×) then loses its heard label whatever
the correlation options count its looks as: A_r is pinned after a few looks and the table's ratio decides. With
K = ``labelled_hallway_looks`` the hallway is bounded like a room category in a labelled region whose appearance
counts as at most K independent looks (N_eff of ``FactorGraphSemantics.appearance_looks``: with
``appearance_region_correlation`` ρ and ``appearance_correlation_length`` one room's nodes count ≤ 1/ρ, a corridor's
many places add up), i.e. a region the size of a room or two, not a corridor with a room's node in it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def bounded_categories(rooms: NDArray[np.bool_], looks: float, max_looks: float | None) -> NDArray[np.bool_]:
    """The categories the labelled appearance bound clips in a region of ``looks`` effective looks: ``rooms`` (every
    category but the unbounded hallway), and every category when ``max_looks`` is set and ``looks`` ≤ it."""
    if max_looks is None or looks > max_looks:
        return rooms
    return np.ones_like(rooms)
