"""Community clustering on Dask distributed: partitioned descriptors, a similarity graph assembled from blocks.

The same three stages as :func:`mapping.urban.pipeline.run_communities`, and the same result:

1. **Descriptors, partitioned.** Frames are cut into chunks; each chunk's slot features are computed on
   a worker (:func:`mapping.urban.features.frame_slots_from_files`) and stacked in route order.
2. **Candidate graph, in blocks.** The prepared vectors (and, above ``exact_max`` frames, a faiss IVF index
   trained once here with the library's seed and sample rule) are broadcast to the workers; each task finds
   the nearest-neighbour candidates of one block of query frames. Blocks come back in order and are joined
   with the temporal-window edges exactly as :func:`mapping.urban.similarity_graph.knn_graph` joins them,
   so the graph is the single-process graph, edge for edge (tests/hardening/test_distributed_communities.py).
3. **Communities**, on the client: igraph/leidenalg, one process (Leiden is not distributed; at 10^6 frames
   it takes about a minute, see benchmarks/results/urban_million.md).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mapping.config import UrbanConfig
from mapping.urban.similarity import SimilarityName, prepare
from mapping.urban.similarity_graph import SimilarityGraph, assemble_knn_graph, import_faiss

Client = Any  # distributed.Client; imported lazily so `import mapping.batch` stays light
NPROBE = 12  # as mapping.urban.similarity_graph


def _unit(x: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(x, axis=1, keepdims=True)
    return np.ascontiguousarray(x / np.where(n > 0, n, 1.0), dtype=np.float32)


def _exact_block(u: np.ndarray, start: int, stop: int, kc: int) -> np.ndarray:
    """Top-``kc`` cosine candidates of rows ``start:stop`` against all rows (no self-neighbour)."""
    sim = u[start:stop] @ u.T
    sim[np.arange(stop - start), np.arange(start, stop)] = -np.inf
    return np.argpartition(-sim, kc - 1, axis=1)[:, :kc].astype(np.int64)


def _ivf_block(index_bytes: np.ndarray, u: np.ndarray, start: int, stop: int, kc: int, nprobe: int) -> np.ndarray:
    """Top-``kc`` IVF candidates of rows ``start:stop``; the query itself dropped, short rows padded with self."""
    faiss = import_faiss()

    index = faiss.deserialize_index(index_bytes)
    index.nprobe = min(nprobe, index.nlist)
    _, idx = index.search(u[start:stop], kc + 1)
    out = np.empty((stop - start, kc), np.int64)
    for r, row in enumerate(idx):
        q = start + r
        row = row[(row != q) & (row >= 0)]
        out[r, : min(kc, row.size)] = row[:kc]
        out[r, row.size :] = q  # self-pairs are removed when the graph is assembled
    return out


def _train_ivf(u: np.ndarray, seed: int) -> np.ndarray:
    """The IVF index of :mod:`mapping.urban.similarity_graph` (√N lists, seeded sample), serialised."""
    faiss = import_faiss()

    n, d = u.shape
    nlist = max(1, int(np.sqrt(n)))
    index = faiss.IndexIVFFlat(faiss.IndexFlatIP(d), d, nlist, faiss.METRIC_INNER_PRODUCT)
    index.cp.seed = seed
    rng = np.random.default_rng(seed)
    index.train(u[rng.choice(n, size=min(n, 64 * nlist), replace=False)])
    index.add(u)
    return faiss.serialize_index(index)


def blocked_knn_graph(
    x: np.ndarray,
    similarity: SimilarityName,
    *,
    client: Client,
    k: int = 15,
    window: int = 8,
    exact_max: int = 20000,
    seed: int = 0,
    block: int = 50_000,
) -> SimilarityGraph:
    """:func:`~mapping.urban.similarity_graph.knn_graph` with the candidate search split into worker blocks."""
    n = len(x)
    if n > 1 and k > 0:
        kc = min(n - 1, k if similarity == "l2" else 2 * k)
        u = _unit(x)
        [u_remote] = client.scatter([u], broadcast=True)
        bounds = [(s, min(n, s + block)) for s in range(0, n, block)]
        if n <= exact_max:
            futures = [client.submit(_exact_block, u_remote, s, e, kc, pure=False) for s, e in bounds]
        else:
            [index_remote] = client.scatter([_train_ivf(u, seed)], broadcast=True)
            futures = [client.submit(_ivf_block, index_remote, u_remote, s, e, kc, NPROBE, pure=False) for s, e in bounds]
        cand = np.concatenate(client.gather(futures))
        del u_remote, futures
    else:
        cand = None
    return assemble_knn_graph(x, cand, similarity, k=k, window=window)


def _slots_chunk(frames: list[Any], classes: Any, cfg: UrbanConfig, frames_file: str) -> Any:
    from mapping.urban.features import SlotFeatures, frame_slots_from_files

    return SlotFeatures.stack([frame_slots_from_files(f, classes=classes, cfg=cfg, frames_file=frames_file)
                               for f in frames])  # fmt: skip


def distributed_communities(
    route_dir: str | Path,
    *,
    client: Client,
    settings: UrbanConfig | None = None,
    block: int = 50_000,
    chunk: int = 100,
    progress: Callable[[float, str], None] | None = None,
    should_cancel: Callable[[], bool] | None = None,
) -> Any:
    """:func:`mapping.urban.pipeline.run_communities` with stages 1-2 on ``client``'s workers."""
    from distributed import as_completed

    from mapping.urban.communities import Cancelled
    from mapping.urban.descriptors import descriptors
    from mapping.urban.evaluation import per_area_accuracy
    from mapping.urban.features import SlotFeatures
    from mapping.urban.pipeline import build_result, communities_of_graph
    from mapping.urban.route import read_route

    cfg = settings or UrbanConfig()
    report = progress or (lambda f, m: None)
    cancelled = should_cancel or (lambda: False)
    report(0.0, "reading route")
    route = read_route(route_dir)
    ff = str(route.root / "frames.jsonl")
    chunks = [route.frames[i : i + chunk] for i in range(0, len(route.frames), chunk)]
    futures = [client.submit(_slots_chunk, c, route.classes, cfg, ff, pure=False) for c in chunks]
    for n_done, _ in enumerate(as_completed(futures), start=1):
        report(0.02 + 0.6 * n_done / len(futures), "extracting entities and centroids")
        if cancelled():
            client.cancel(futures)
            raise Cancelled("cancelled during feature extraction")
    slots = SlotFeatures.stack(client.gather(futures))
    desc = descriptors(slots, case=cfg.descriptor)
    report(0.65, "clustering")
    if cfg.graph == "dense":
        from mapping.urban.similarity_graph import dense_graph

        graph = dense_graph(prepare(desc, cfg.similarity), cfg.similarity)
    else:
        graph = blocked_knn_graph(prepare(desc, cfg.similarity), cfg.similarity, client=client, k=cfg.knn,
                                  window=cfg.temporal_window, exact_max=cfg.exact_knn_max_frames, seed=cfg.seed,
                                  block=block)  # fmt: skip
    if cancelled():
        raise Cancelled("cancelled after building the graph")
    part, sweep = communities_of_graph(graph, cfg=cfg, should_cancel=should_cancel,
                                       progress=lambda f: report(0.65 + 0.34 * f, "sweep"))  # fmt: skip
    result = build_result(route.names, part, sweep, cfg=cfg, graph_kind=graph.kind)
    if route.truth is not None:
        result.evaluation = per_area_accuracy(
            [route.truth.get(n, -1) for n in route.names], part.membership.tolist()
        ).summary()
    report(1.0, "done")
    return result
