"""The community job end to end (Urban-paper Fig. 1): route -> descriptors -> graph -> communities.

:func:`run_communities` is what the server's background job calls: it reports ``progress(fraction,
message)`` and polls ``should_cancel()`` between stages and chunks (raising ``Cancelled``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from mapping.config import UrbanConfig
from mapping.urban.communities import (
    Cancelled, Partition, PartitionRule, best_partition, check_supported, sweep_resolution,
)  # fmt: skip
from mapping.urban.descriptors import descriptors, smooth_along_route
from mapping.urban.evaluation import per_area_accuracy
from mapping.urban.features import has_depth, monocular_mode, resolve_monocular, route_slots
from mapping.urban.result import CommunityResult, SweepEntry
from mapping.urban.route import read_route
from mapping.urban.similarity import prepare
from mapping.urban.similarity_graph import SimilarityGraph, build_graph, revisit_edges, weight_temporal

Progress = Callable[[float, str], None]
ShouldCancel = Callable[[], bool]


def cluster_descriptors(
    desc: np.ndarray,
    *,
    cfg: UrbanConfig,
    should_cancel: ShouldCancel | None = None,
    progress: Callable[[float], None] | None = None,
    partition: PartitionRule | None = None,
) -> tuple[Partition, list[Partition] | None, SimilarityGraph]:
    """Similarity graph of (N, d) descriptors and its communities (fixed γ, or the γ sweep; ``partition``: as in
    :func:`communities_of_graph`).

    With ``cfg.descriptor_smoothing`` the descriptors are first averaged along the route, and with
    ``cfg.knn_exclude`` kNN neighbours are searched beyond that many frames only (both off by default)."""
    x = prepare(smooth_along_route(desc, cfg.descriptor_smoothing), cfg.similarity)
    graph = build_graph(
        x, cfg.similarity, kind=cfg.graph, k=cfg.knn, window=cfg.temporal_window,
        exact_max=cfg.exact_knn_max_frames, seed=cfg.seed, exclude=cfg.knn_exclude,
    )  # fmt: skip
    if should_cancel is not None and should_cancel():
        raise Cancelled("cancelled after building the graph")
    part, parts = communities_of_graph(graph, cfg=cfg, should_cancel=should_cancel, progress=progress,
                                       partition=partition)
    return part, parts, graph


def communities_of_graph(
    graph: SimilarityGraph,
    *,
    cfg: UrbanConfig,
    should_cancel: ShouldCancel | None = None,
    progress: Callable[[float], None] | None = None,
    partition: PartitionRule | None = None,
) -> tuple[Partition, list[Partition] | None]:
    """Communities of a frame graph (fixed γ, or the γ sweep), shared by the local and distributed pipelines;
    ``partition`` makes a γ's partition from its seed runs (default :func:`~mapping.urban.communities.best_partition`).

    The kNN graph's temporal-window edges weigh ``cfg.route_edge_weight`` × their similarity, and with
    ``cfg.resolution_rule = "revisit_modularity"`` the sweep keeps the partition of highest modularity on the
    edges beyond the window (both not in the paper; docs/urban.md)."""
    if graph.kind == "knn":
        graph = weight_temporal(graph, window=cfg.temporal_window, weight=cfg.route_edge_weight)
    g = graph.to_igraph()
    kw = dict(algorithm=cfg.algorithm, implementation=cfg.implementation, seed=cfg.seed, n_seeds=cfg.n_seeds,
              should_cancel=should_cancel)  # fmt: skip
    if cfg.resolution is not None:
        return (partition or best_partition)(g, resolution=cfg.resolution, **kw), None
    score = None
    if cfg.resolution_rule == "revisit_modularity":
        score = revisit_edges(graph, window=cfg.temporal_window).to_igraph()
    return sweep_resolution(g, grid=cfg.sweep, progress=progress, score_graph=score, partition=partition,
                            **kw)  # type: ignore[arg-type]


def build_result(
    names: list[str], part: Partition, sweep: list[Partition] | None, *, cfg: UrbanConfig, graph_kind: str
) -> CommunityResult:
    return CommunityResult(
        communities={n: int(c) for n, c in zip(names, part.membership)},
        modularity=round(part.modularity, 6),
        algorithm=cfg.algorithm,
        implementation=cfg.implementation,
        resolution=part.resolution,
        descriptor=cfg.descriptor,
        similarity=cfg.similarity,
        graph=graph_kind,  # type: ignore[arg-type]
        seed=part.seed,
        confidence={n: round(float(c), 4) for n, c in zip(names, part.confidence)},
        n_communities=part.n_communities,
        sweep=None
        if sweep is None
        else [
            SweepEntry(resolution=p.resolution, modularity=round(p.modularity, 6), n_communities=p.n_communities,
                       stability=round(p.stability, 4), chosen=p is part)  # fmt: skip
            for p in sweep
        ],
        knn=cfg.knn if graph_kind == "knn" else None,
        temporal_window=cfg.temporal_window if graph_kind == "knn" else None,
        temporal_weight=cfg.route_edge_weight if graph_kind == "knn" else None,
        resolution_rule=cfg.resolution_rule if sweep is not None else None,
        n_seeds=cfg.n_seeds,
    )


def run_communities(
    route_dir: str | Path,
    *,
    settings: UrbanConfig | None = None,
    progress: Progress | None = None,
    should_cancel: ShouldCancel | None = None,
    index_out: str | Path | None = None,
) -> CommunityResult:
    """Semantic communities of a route folder; ``index_out`` also saves the localisation index (.npz)."""
    cfg = settings or UrbanConfig()
    check_supported(cfg.algorithm, cfg.implementation)
    report = progress or (lambda f, m: None)
    t0 = time.perf_counter()
    report(0.0, "reading route")
    route = read_route(route_dir)
    cfg = resolve_monocular(cfg, route)  # "auto": flat ground on a route without depth (saved in the index)
    t1 = time.perf_counter()
    slots = route_slots(
        route, cfg=cfg, should_cancel=should_cancel,
        progress=lambda f: report(0.02 + 0.6 * f, "extracting entities and centroids"),
    )  # fmt: skip
    t2 = time.perf_counter()
    report(0.62, "building descriptors")
    desc = descriptors(slots, case=cfg.descriptor)
    report(0.65, "clustering")
    part, sweep, graph = cluster_descriptors(
        desc, cfg=cfg, should_cancel=should_cancel, progress=lambda f: report(0.65 + 0.34 * f, "community sweep")
    )
    t3 = time.perf_counter()
    result = build_result(route.names, part, sweep, cfg=cfg, graph_kind=graph.kind)
    if not all(has_depth(f) for f in route.frames):
        result.monocular = monocular_mode(cfg, route)
    result.timings = {"read": round(t1 - t0, 3), "features": round(t2 - t1, 3), "cluster": round(t3 - t2, 3)}
    if route.truth is not None:
        result.evaluation = per_area_accuracy(
            [route.truth.get(n, -1) for n in route.names], part.membership.tolist()
        ).summary()
    if index_out is not None:
        save_index(index_out, names=route.names, desc=desc, membership=part.membership, cfg=cfg,
                   classes=route.classes.to_json())  # fmt: skip
    report(1.0, "done")
    return result


def save_index(
    path: str | Path, *, names: list[str], desc: np.ndarray, membership: np.ndarray, cfg: UrbanConfig,
    classes: dict[str, object],
) -> None:
    """What :mod:`mapping.urban.localisation` needs: raw descriptors, communities, settings, class table."""
    np.savez_compressed(
        Path(path), names=np.array(names), descriptors=desc, membership=membership,
        settings=np.array(cfg.model_dump_json()), classes=np.array(json.dumps(classes)),
    )  # fmt: skip
