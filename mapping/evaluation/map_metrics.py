"""The four metrics of ICRA 2014 §V on one map against a tour's truth, with the ground-truth ceiling.

``evaluate_map(map, truth)`` is the entry point the CLI and the benchmarks call. The ceiling is
the same topological error and S_c computed for the ground-truth segmentation itself (true
regions, adjacency from the tour): no segmentation of these nodes can be more compact without
merging true regions, so S_c of a map is read against it (it is 1 only when no close pair
straddles a true boundary).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict

from mapping.config import EvaluationConfig
from mapping.errors import InputError
from mapping.evaluation.node_truth import node_truth, truth_region_edges
from mapping.evaluation.segmentation_metrics import best_matches, mean_by_category
from mapping.evaluation.semantic_metrics import semantic_accuracy
from mapping.evaluation.topology_metrics import TopologyScores, close_pairs, topology_scores
from mapping.io.truth import Truth, read_truth
from mapping.semantic_map import SemanticMap, read_map


class RegionScore(BaseModel):
    """One ground-truth region: its category, node count, best Jaccard and semantic accuracy."""

    model_config = ConfigDict(frozen=True)

    region: str
    category: str
    nodes: int
    best_region: int
    segmentation_accuracy: float
    semantic_accuracy: float


class CategoryScores(BaseModel):
    """Per category type (Table II rows): region-averaged scores and the topology of its close pairs."""

    model_config = ConfigDict(frozen=True)

    category: str
    regions: int
    nodes: int
    segmentation_accuracy: float
    semantic_accuracy: float
    topology: TopologyScores
    ceiling: TopologyScores


class MapMetrics(BaseModel):
    """All of §V for one map: overall, per category, per true region, and the ground-truth ceiling."""

    model_config = ConfigDict(frozen=True)

    nodes: int
    map_regions: int
    true_regions: int
    topology: TopologyScores
    ceiling: TopologyScores
    segmentation_accuracy: float
    semantic_accuracy: float
    by_category: list[CategoryScores]
    by_region: list[RegionScore]
    config: EvaluationConfig


def _subset(pairs: np.ndarray, mask: np.ndarray) -> np.ndarray:
    return pairs[mask[pairs[:, 0]] | mask[pairs[:, 1]]] if len(pairs) else pairs


def evaluate_map(
    semantic_map: SemanticMap,
    truth: Truth,
    *,
    config: EvaluationConfig | None = None,
    source: str = "map",
) -> MapMetrics:
    """Topological error, S_c (eq. 13), segmentation and semantic accuracy of ``semantic_map``."""
    cfg = config or EvaluationConfig()
    # 1. Each node's true pose, region and category, in time order.
    nt = node_truth(semantic_map, truth, tolerance=cfg.truth_time_tolerance, source=source)
    if len(nt.node_ids) == 0:
        raise ValueError("the map has no nodes")
    # 2. Close pairs in TRUE positions (independent of the map's metric error).
    pairs = close_pairs(
        nt.true_poses[:, :2], distance=cfg.close_pair_distance, include_consecutive=cfg.include_consecutive_pairs
    )
    map_labels: list[int] = [int(r) for r in nt.map_regions]
    map_edges = [(int(a), int(b)) for a, b in semantic_map.region_edges]
    true_edges = truth_region_edges(truth)
    # 3. Topological error and compactness of the map, and of the ground truth (the ceiling).
    topo = topology_scores(map_labels, map_edges, pairs, max_hops=cfg.max_hops)
    ceiling = topology_scores(nt.true_regions, true_edges, pairs, max_hops=cfg.max_hops)
    # 4. Best Jaccard per true region; cosine of each node's region category with the truth.
    matches = best_matches(nt.true_regions, map_labels)
    jac = {g: m.score for g, m in matches.items()}
    dists = {r.id: r.category for r in semantic_map.regions}
    sem = semantic_accuracy(nt.true_regions, nt.true_categories, [dists[r] for r in map_labels])
    # A true region's category is the one its nodes' truth records carry.
    node_cat = {g: c for g, c in zip(nt.true_regions, nt.true_categories, strict=True)}
    sizes = {g: nt.true_regions.count(g) for g in jac}
    by_region = [
        RegionScore(
            region=g,
            category=node_cat[g],
            nodes=sizes[g],
            best_region=matches[g].region,
            segmentation_accuracy=jac[g],
            semantic_accuracy=sem[g],
        )
        for g in sorted(jac)
    ]
    # 5. Per category: region-averaged scores; topology over pairs touching a node of that type.
    seg_cat = mean_by_category(jac, node_cat)
    sem_cat = mean_by_category(sem, node_cat)
    true_cat = np.array(nt.true_categories)
    by_category = []
    for c in seg_cat:
        mask = true_cat == c
        sub = _subset(pairs, mask)
        by_category.append(
            CategoryScores(
                category=c,
                regions=sum(1 for r in by_region if r.category == c),
                nodes=int(mask.sum()),
                segmentation_accuracy=seg_cat[c],
                semantic_accuracy=sem_cat[c],
                topology=topology_scores(map_labels, map_edges, sub, max_hops=cfg.max_hops),
                ceiling=topology_scores(nt.true_regions, true_edges, sub, max_hops=cfg.max_hops),
            )
        )
    return MapMetrics(
        nodes=len(nt.node_ids),
        map_regions=len(semantic_map.regions),
        true_regions=len(jac),
        topology=topo,
        ceiling=ceiling,
        segmentation_accuracy=float(np.mean(list(jac.values()))),
        semantic_accuracy=float(np.mean(list(sem.values()))),
        by_category=by_category,
        by_region=by_region,
        config=cfg,
    )


def evaluate_map_files(map_path: str | Path, tour: str | Path, *, config: EvaluationConfig | None = None) -> MapMetrics:
    """:func:`evaluate_map` on a map JSON file and a tour folder (or a ``truth.jsonl`` file)."""
    t = Path(tour)
    if t.is_dir() and not (t / "truth.jsonl").exists():
        raise InputError(t / "truth.jsonl", 0, "", "does not exist: the tour has no ground truth to score against")
    return evaluate_map(read_map(map_path), read_truth(t), config=config, source=str(map_path))
