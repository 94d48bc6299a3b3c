"""``merge.label_overlap``: a merge that would carry a heard label onto a region whose own belief disagrees is refused.

Deviation from ICRA 2014 §IV-A.3, which merges whatever the scans explain, and from §IV-C, where a merged region's
category C_r simply gathers both regions' factors (Fig. 4): a heard label (one "this is the office", ρ 0.8, ≈ 16× on
C_r) is about the place where it was said, and a scan-explained merge with a neighbour the appearance calls something
else spreads that label over every node of the neighbour, so narration makes the map worse (issue 19 item 4; the
varied bed's lab_b_scan seed 1, ``benchmarks/results/notes/issue19-openplan.md``). With ``label_overlap`` set, two
regions of which at least one holds a heard label (:meth:`SemanticLayer.label_span` ≥ ``log HEARD_LABEL_RATIO``, the
same test as the region extent cue's) do not merge when the Bhattacharyya coefficient Σ_c √(P_a(c) P_b(c)) of their
category beliefs P(C_r | ·) (eq. 4's marginals, each with its own factors) is below ``label_overlap``.
"""

from __future__ import annotations

import numpy as np

from mapping.semantic_layer import SemanticLayer
from mapping.semantics.region_extent import HEARD_LABEL_RATIO


def belief_overlap(layer: SemanticLayer, a: int, b: int) -> float:
    """The Bhattacharyya coefficient Σ_c √(P_a(c) P_b(c)) of regions ``a`` and ``b``'s category beliefs (1 = equal,
    0 = disjoint)."""
    pa, pb = layer.category_distribution(a), layer.category_distribution(b)
    return float(np.sqrt(np.clip(pa, 0.0, None) * np.clip(pb, 0.0, None)).sum())


def label_conflict(layer: SemanticLayer, a: int, b: int, *, min_overlap: float,
                   heard_ratio: float = HEARD_LABEL_RATIO) -> bool:
    """Whether merging ``a`` and ``b`` would join a region holding a heard label (label message into C_r spanning
    ≥ ``heard_ratio``) to one whose category belief overlaps it by less than ``min_overlap``."""
    log_heard = float(np.log(heard_ratio))
    if max(layer.label_span(a), layer.label_span(b)) < log_heard:
        return False
    return belief_overlap(layer, a, b) < min_overlap
