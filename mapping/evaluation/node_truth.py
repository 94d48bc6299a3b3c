"""Ground truth of each map node, and the ground-truth segmentation and topology of a tour.

A node's truth is the ``truth.jsonl`` record at the node's ``t`` (:meth:`Truth.at`, nearest
record). The true region adjacency is the one the tour itself shows: two true regions are
adjacent when consecutive truth records (at least one per scan) stand in them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mapping.errors import InputError
from mapping.io.truth import Truth
from mapping.semantic_map import SemanticMap


@dataclass(frozen=True)
class NodeTruth:
    """Map nodes in time order with their truth: ``(N,)`` ids, ``(N, 3)`` true poses, true region and category."""

    node_ids: NDArray[np.int64]
    map_regions: NDArray[np.int64]
    true_poses: NDArray[np.float64]
    true_regions: list[str]
    true_categories: list[str]


def node_truth(semantic_map: SemanticMap, truth: Truth, *, tolerance: float = 0.5, source: str = "map") -> NodeTruth:
    """Look each node's truth up at its ``t``; a node with no record within ``tolerance`` s is an error.

    The check catches a map evaluated against the wrong tour, which would otherwise score garbage.
    """
    order = sorted(range(len(semantic_map.nodes)), key=lambda i: (semantic_map.nodes[i].t, semantic_map.nodes[i].id))
    poses, regions, cats = [], [], []
    for i in order:
        n = semantic_map.nodes[i]
        rec = truth.at(n.t)
        if abs(rec.t - n.t) > tolerance:
            raise InputError(
                source, 0, f"nodes[{i}].t", f"no truth record within {tolerance:g} s of t={n.t!r} (nearest {rec.t!r})"
            )
        poses.append((rec.x, rec.y, rec.theta))
        regions.append(rec.region)
        cats.append(rec.category)
    nodes = [semantic_map.nodes[i] for i in order]
    return NodeTruth(
        node_ids=np.array([n.id for n in nodes], dtype=np.int64),
        map_regions=np.array([n.region for n in nodes], dtype=np.int64),
        true_poses=np.array(poses, dtype=float).reshape(-1, 3),
        true_regions=regions,
        true_categories=cats,
    )


def truth_region_edges(truth: Truth) -> list[tuple[str, str]]:
    """Sorted unordered pairs of true regions that consecutive truth records join."""
    edges: set[tuple[str, str]] = set()
    for a, b in zip(truth.records, truth.records[1:], strict=False):
        if a.region != b.region:
            edges.add((min(a.region, b.region), max(a.region, b.region)))
    return sorted(edges)
