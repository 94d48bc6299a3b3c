"""Per-area accuracy as Urban-paper Tables 1-2, and the consecutive-chunking floor.

Accuracy of an area = % of its ground-truth frames in the community matched to it. The paper does not
say how communities are matched to areas; here the matching is one-to-one, maximising the total of
correctly placed frames (Hungarian assignment, scipy). An area left without a community scores 0
(the paper's "-"). Frames with truth −1 (unknown) are ignored.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment


@dataclass(frozen=True)
class AreaAccuracy:
    per_area: dict[int, float]  # area -> fraction of its frames in its matched community
    matched: dict[int, int | None]  # area -> community (None: not detected)
    n_communities: int

    @property
    def mean(self) -> float:
        return float(np.mean(list(self.per_area.values()))) if self.per_area else 0.0

    def summary(self) -> dict[str, object]:
        return {
            "mean_per_area": round(self.mean, 4),
            "per_area": {str(a): round(v, 4) for a, v in self.per_area.items()},
            "matched": {str(a): c for a, c in self.matched.items()},
            "n_communities": self.n_communities,
        }


def per_area_accuracy(truth: Sequence[int], predicted: Sequence[int]) -> AreaAccuracy:
    t = np.asarray(truth, np.int64)
    p = np.asarray(predicted, np.int64)
    keep = t >= 0
    t, p = t[keep], p[keep]
    areas = np.unique(t)
    comms = np.unique(p)
    ai = np.searchsorted(areas, t)
    ci = np.searchsorted(comms, p)
    overlap = np.zeros((areas.size, comms.size), np.int64)
    np.add.at(overlap, (ai, ci), 1)
    rows, cols = linear_sum_assignment(-overlap)
    size = overlap.sum(1)
    per_area = {int(a): 0.0 for a in areas}
    matched: dict[int, int | None] = {int(a): None for a in areas}
    for r, c in zip(rows, cols):
        per_area[int(areas[r])] = float(overlap[r, c] / size[r])
        matched[int(areas[r])] = int(comms[c])
    return AreaAccuracy(per_area, matched, int(comms.size))


def chunking_floor(truth: Sequence[int], n_chunks: int) -> AreaAccuracy:
    """The floor: cut the route into ``n_chunks`` consecutive equal chunks and score them as communities."""
    n = len(truth)
    chunks = np.minimum(np.arange(n) * n_chunks // max(n, 1), n_chunks - 1)
    return per_area_accuracy(truth, chunks)
