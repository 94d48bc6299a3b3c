"""Segmentation accuracy (ICRA 2014 §V-C, Table II): best Jaccard index per ground-truth region.

For a true region G (the set of map nodes whose truth stands in it) the score is
max_R |G ∩ R| / |G ∪ R| over the map's regions R (node sets). Per category the scores of that
category's true regions are averaged with equal weight per region (the paper does not say how
regions are pooled into a type; per-region averaging keeps one huge hallway from hiding the rest).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Hashable, Mapping, Sequence
from typing import Generic, NamedTuple, TypeVar

import numpy as np

G = TypeVar("G", bound=Hashable)
R = TypeVar("R", bound=Hashable)


class Match(NamedTuple, Generic[R]):
    """The best map region for one true region and its Jaccard index."""

    score: float
    region: R


def best_matches(true_labels: Sequence[G], map_labels: Sequence[R]) -> dict[G, Match[R]]:
    """True region → best-Jaccard map region, for per-node labels of equal length (ties: first in sort order)."""
    if len(true_labels) != len(map_labels):
        raise ValueError("one true and one map label per node")
    true_sets: dict[G, set[int]] = defaultdict(set)
    map_sets: dict[R, set[int]] = defaultdict(set)
    for k, (g, r) in enumerate(zip(true_labels, map_labels, strict=True)):
        true_sets[g].add(k)
        map_sets[r].add(k)
    out: dict[G, Match[R]] = {}
    for g, gs in true_sets.items():
        # Only map regions that share a node with G can beat 0.
        cands = sorted({map_labels[k] for k in gs}, key=lambda r: (str(type(r)), r))
        scores = [len(gs & map_sets[r]) / len(gs | map_sets[r]) for r in cands]
        k = int(np.argmax(scores))
        out[g] = Match(scores[k], cands[k])
    return out


def best_jaccard(true_labels: Sequence[G], map_labels: Sequence[R]) -> dict[G, float]:
    """True region → best Jaccard index |G ∩ R| / |G ∪ R| over map regions R."""
    return {g: m.score for g, m in best_matches(true_labels, map_labels).items()}


def mean_by_category(scores: Mapping[G, float], categories: Mapping[G, str]) -> dict[str, float]:
    """Average per-region scores within each category (equal weight per region), categories sorted."""
    groups: dict[str, list[float]] = defaultdict(list)
    for g, s in scores.items():
        groups[categories[g]].append(s)
    return {c: float(np.mean(v)) for c, v in sorted(groups.items())}
