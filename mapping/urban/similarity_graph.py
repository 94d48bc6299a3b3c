"""Frame graphs for community detection: the paper's dense matrix M (§3.2), or a sparse kNN graph.

The dense graph links every pair of frames with its similarity, O(N²) edges, as the paper does.
The sparse graph (not in the paper, for routes of 10⁴-10⁵ frames) keeps, per frame, its ``k`` most
similar frames in descriptor space (loop closures, revisits) plus the next ``window`` frames along
the route (route contiguity); each edge weighs the exact similarity of its two frames.

Neighbour search: exact blocked matrix products up to ``exact_max`` frames. Above, each frame's
neighbours are searched among *keyframes* only (every s-th frame, at most ``keyframes`` of them),
still by exact blocked products: a drive's consecutive frames are near-duplicates, so a revisit is
found through the keyframes of the earlier visit, and the temporal window keeps every frame linked
to its own keyframes. ``large="faiss"`` uses a faiss IVF index over all frames instead (inner
product, seeded coarse k-means, 12 of √N lists probed); on this 2-core machine it was slower
(IVF lists are unbalanced on redundant drives). Exact kd-trees do not finish in 300 dimensions. Candidates are found by cosine on the measure's prepared
vectors (exactly the L2-score order for ``l2``; a close proxy for ``sad`` and ``jaccard``, whose
``2k`` cosine candidates are re-ranked by the exact measure).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import igraph as ig
import numpy as np

from mapping.urban.similarity import SimilarityName, pair_scores, pairwise

GraphKind = Literal["dense", "knn"]


@dataclass(frozen=True)
class SimilarityGraph:
    """Undirected weighted frame graph: ``edges`` (E, 2) with i < j, ``weights`` (E,) in (0, 1]."""

    n: int
    edges: np.ndarray
    weights: np.ndarray
    kind: GraphKind

    def to_igraph(self) -> ig.Graph:
        g = ig.Graph(n=self.n, edges=self.edges, directed=False)
        g.es["weight"] = self.weights
        return g


def dense_graph(x: np.ndarray, similarity: SimilarityName) -> SimilarityGraph:
    """All pairs i < j of prepared rows ``x`` weighted by the similarity matrix M (paper §3.2)."""
    m = pairwise(x, x, similarity)
    i, j = np.triu_indices(len(x), 1)
    w = m[i, j].astype(np.float64)
    keep = w > 0  # modularity needs positive weights; a zero similarity is no edge
    return SimilarityGraph(len(x), np.column_stack([i[keep], j[keep]]), w[keep], "dense")


def _unit(x: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(x, axis=1, keepdims=True)
    return np.ascontiguousarray(x / np.where(n > 0, n, 1.0), dtype=np.float32)


def _exact_candidates(u: np.ndarray, kc: int, block: int = 2048, stride: int = 1, exclude: int = 0) -> np.ndarray:
    """(N, kc) most cosine-similar frames among every ``stride``-th frame (exact, blocked BLAS); with
    ``exclude`` > 0 only frames more than ``exclude`` frames away in time are candidates (when fewer
    remain, the nearest excluded ones pad the row: their similarity is -inf, and they are dropped later)."""
    n = len(u)
    keys = np.arange(0, n, stride)
    ref = np.ascontiguousarray(u[keys])
    kc = min(kc, len(keys) - 1)
    out = np.empty((n, kc), np.int64)
    for s in range(0, n, block):
        sim = u[s : s + block] @ ref.T
        rows = np.arange(s, min(s + block, n))
        own = rows % stride == 0  # a keyframe is not its own neighbour
        sim[np.nonzero(own)[0], rows[own] // stride] = -np.inf
        if exclude > 0:
            sim[np.abs(rows[:, None] - keys[None, :]) <= exclude] = -np.inf
        out[s : s + block] = keys[np.argpartition(-sim, kc - 1, axis=1)[:, :kc]]
    return out


def import_faiss() -> Any:
    """The faiss module, an optional extra (``semmap[faiss]``): only the IVF searches use it (``large="faiss"``
    here, and the distributed graph above ``exact_max`` frames in :mod:`mapping.batch.communities`)."""
    try:
        import faiss
    except ModuleNotFoundError:
        msg = "faiss: the IVF neighbour search needs faiss-cpu (pip install 'semmap[faiss]')"
        raise ModuleNotFoundError(msg) from None
    return faiss


def _faiss_candidates(u: np.ndarray, kc: int, *, seed: int, nprobe: int = 12) -> np.ndarray:
    faiss = import_faiss()

    n, d = u.shape
    nlist = max(1, int(np.sqrt(n)))
    quantiser = faiss.IndexFlatIP(d)
    index = faiss.IndexIVFFlat(quantiser, d, nlist, faiss.METRIC_INNER_PRODUCT)
    index.cp.seed = seed
    rng = np.random.default_rng(seed)
    train = u[rng.choice(n, size=min(n, 64 * nlist), replace=False)]
    index.train(train)
    index.add(u)
    index.nprobe = min(nprobe, nlist)
    _, idx = index.search(u, kc + 1)
    out = np.empty((n, kc), np.int64)
    for r in range(n):  # drop the query itself (or the last extra when a duplicate displaced it)
        row = idx[r][idx[r] != r]
        row = row[row >= 0]
        out[r, : min(kc, row.size)] = row[:kc]
        if row.size < kc:
            out[r, row.size :] = r  # padding self-pairs are removed below
    return out


def knn_graph(
    x: np.ndarray,
    similarity: SimilarityName,
    *,
    k: int = 15,
    window: int = 8,
    exact_max: int = 20000,
    seed: int = 0,
    large: Literal["keyframes", "faiss"] = "keyframes",
    keyframes: int = 5000,
    exclude: int = 0,
) -> SimilarityGraph:
    """Sparse graph: ``k`` nearest frames in descriptor space ∪ the next ``window`` frames in time.

    ``exclude`` > 0 (not in the paper): the ``k`` neighbours are searched only among frames more than
    ``exclude`` frames away in time, so every kNN edge links the frame to another visit; the temporal
    window alone ties it to its own stretch of route."""
    n = len(x)
    if exclude > 0 and n > exact_max and large == "faiss":
        raise ValueError("exclude: the faiss search has no temporal exclusion; use large='keyframes'")
    if n > 1 and k > 0:
        kc = min(n - 1, k if similarity == "l2" else 2 * k)
        u = _unit(x)
        if n <= exact_max:
            cand = _exact_candidates(u, kc, exclude=exclude)
        elif large == "keyframes":
            cand = _exact_candidates(u, kc, stride=int(np.ceil(n / keyframes)), exclude=exclude)
        else:
            cand = _faiss_candidates(u, kc, seed=seed)
    else:
        cand = None
    if cand is not None and exclude > 0:
        # Rows with fewer than kc frames beyond the exclusion were padded with excluded ones: drop those.
        far = np.abs(cand - np.arange(n)[:, None]) > exclude
        cand = np.where(far, cand, np.arange(n)[:, None])  # a self-pair, removed by assemble_knn_graph
    return assemble_knn_graph(x, cand, similarity, k=k, window=window)


def assemble_knn_graph(
    x: np.ndarray, cand: np.ndarray | None, similarity: SimilarityName, *, k: int, window: int
) -> SimilarityGraph:
    """The sparse graph from nearest-neighbour candidates ``(n, kc)`` (or none): candidates re-ranked by the exact
    measure to the top ``k``, joined with the next ``window`` frames in time, deduplicated, weighted, zero weights
    dropped. Shared by :func:`knn_graph` and the distributed builder (:mod:`mapping.batch.communities`)."""
    n = len(x)
    pieces: list[np.ndarray] = []
    if cand is not None:
        kc = cand.shape[1]
        rows = np.repeat(np.arange(n), kc)
        cols = cand.ravel()
        if kc > k:  # re-rank cosine candidates by the exact measure, keep the top k
            s = pair_scores(x, rows, cols, similarity).reshape(n, kc)
            top = np.argsort(-s, axis=1, kind="stable")[:, :k]
            cols = np.take_along_axis(cand, top, axis=1).ravel()
            rows = np.repeat(np.arange(n), k)
        pieces.append(np.column_stack([rows, cols]))
    for step in range(1, min(window, n - 1) + 1):
        a = np.arange(n - step)
        pieces.append(np.column_stack([a, a + step]))
    if not pieces:
        return SimilarityGraph(n, np.zeros((0, 2), np.int64), np.zeros(0), "knn")
    e = np.concatenate(pieces)
    e = e[e[:, 0] != e[:, 1]]
    e = np.sort(e, axis=1)
    e = np.unique(e[:, 0].astype(np.int64) * n + e[:, 1])
    edges = np.column_stack([e // n, e % n])
    w = pair_scores(x, edges[:, 0], edges[:, 1], similarity)
    keep = w > 0
    return SimilarityGraph(n, edges[keep], w[keep], "knn")


def weight_temporal(graph: SimilarityGraph, *, window: int, weight: float) -> SimilarityGraph:
    """The graph with every edge between frames at most ``window`` apart along the route (the temporal
    window's edges, and kNN edges that fall inside it) weighted ``weight`` × its similarity.

    Not in the paper (whose M has no route edges): the window encodes route contiguity, the odometry
    side of a drive, and ``weight`` sets how much it counts against appearance. Modularity is invariant
    to scaling all weights, so only this ratio matters. ``weight`` = 1 returns the graph unchanged."""
    if weight == 1.0 or window <= 0 or len(graph.weights) == 0:
        return graph
    near = (graph.edges[:, 1] - graph.edges[:, 0]) <= window
    return SimilarityGraph(graph.n, graph.edges, np.where(near, weight * graph.weights, graph.weights), graph.kind)


def revisit_edges(graph: SimilarityGraph, *, window: int) -> SimilarityGraph:
    """Only the edges between frames more than ``window`` apart along the route: the links that descriptor
    similarity alone put there (a revisit, a look-alike street), not route contiguity."""
    far = (graph.edges[:, 1] - graph.edges[:, 0]) > window
    return SimilarityGraph(graph.n, graph.edges[far], graph.weights[far], graph.kind)


def build_graph(
    x: np.ndarray,
    similarity: SimilarityName,
    *,
    kind: GraphKind,
    k: int = 15,
    window: int = 8,
    exact_max: int = 20000,
    seed: int = 0,
    exclude: int = 0,
) -> SimilarityGraph:
    if kind == "dense":
        return dense_graph(x, similarity)
    return knn_graph(x, similarity, k=k, window=window, exact_max=exact_max, seed=seed, exclude=exclude)
