"""Semantic accuracy (ICRA 2014 §V-D, Table II): cosine similarity of category distributions with truth.

Each node of a true region G takes its map region's category distribution p; its score is the
cosine similarity of p with the one-hot vector of G's true category c, i.e. p[c] / ‖p‖₂ (0 when the
map has no mass on c). G's score is the mean over its nodes. The paper leaves open whether nodes
are averaged per region or pooled per type; we average per node within a region, then per region
within a type (as for segmentation accuracy).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Hashable, Mapping, Sequence
from typing import TypeVar

G = TypeVar("G", bound=Hashable)


def cosine_to_one_hot(distribution: Mapping[str, float], category: str) -> float:
    """cos(p, e_c) = p[c] / ‖p‖₂ for a distribution ``p`` over category names."""
    norm = math.sqrt(math.fsum(v * v for v in distribution.values()))
    if norm == 0.0:
        return 0.0
    return float(distribution.get(category, 0.0)) / norm


def semantic_accuracy(
    true_labels: Sequence[G],
    true_categories: Sequence[str],
    node_distributions: Sequence[Mapping[str, float]],
) -> dict[G, float]:
    """True region → mean over its nodes of cos(map category distribution, one-hot true category)."""
    sums: dict[G, list[float]] = defaultdict(list)
    for g, c, p in zip(true_labels, true_categories, node_distributions, strict=True):
        sums[g].append(cosine_to_one_hot(p, c))
    return {g: math.fsum(v) / len(v) for g, v in sums.items()}
