"""Topological error (ICRA 2014 §V-A) and compactness S_c = N_s / N_t (eq. 13).

Both start from the close node pairs: pairs of nodes whose TRUE positions are strictly less than
``distance`` (1 m) apart, so the scores do not depend on the map's own metric error. A close pair
is a topological error when its nodes' regions are more than ``max_hops`` (1) hops apart in the
region graph (unreachable counts as infinitely far); it is "same region" for N_s when the hop
count is 0.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Sequence

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import shortest_path
from scipy.spatial import cKDTree


class TopologyScores(BaseModel):
    """Close-pair counts and the two §V scores; the ratios are ``None`` when there is no close pair."""

    model_config = ConfigDict(frozen=True)

    close_pairs: int  # N_t
    same_region: int  # N_s
    far_pairs: int  # close pairs more than max_hops apart
    compactness: float | None  # S_c = N_s / N_t, eq. 13
    topological_error: float | None  # far_pairs / N_t (a fraction; the paper prints it as a %)


def close_pairs(
    positions: NDArray[np.float64], *, distance: float = 1.0, include_consecutive: bool = True
) -> NDArray[np.int64]:
    """Index pairs ``(P, 2)``, i < j, of rows of ``positions`` ``(N, 2)`` strictly closer than ``distance``.

    Rows are nodes in time order, so ``include_consecutive=False`` drops pairs ``(i, i + 1)``.
    """
    pts = np.asarray(positions, dtype=float).reshape(-1, 2)
    if len(pts) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = cKDTree(pts).query_pairs(r=distance, output_type="ndarray").astype(np.int64)
    if len(pairs) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = np.sort(pairs, axis=1)
    d = np.hypot(*(pts[pairs[:, 0]] - pts[pairs[:, 1]]).T)
    keep = d < distance  # query_pairs is "<= r"; the paper's pairs are "< 1 m"
    if not include_consecutive:
        keep &= pairs[:, 1] - pairs[:, 0] != 1
    pairs = pairs[keep]
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def hop_distances(
    labels: Sequence[Hashable], edges: Iterable[tuple[Hashable, Hashable]], pairs: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Region hops between the regions ``labels[i]``, ``labels[j]`` of each pair; ``inf`` when unreachable."""
    names = sorted(set(labels) | {x for e in edges for x in e}, key=repr)
    index = {name: k for k, name in enumerate(names)}
    e = np.array([(index[a], index[b]) for a, b in edges], dtype=np.int64).reshape(-1, 2)
    n = len(names)
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    if len(pairs) == 0:
        return np.zeros(0)
    lab = np.array([index[x] for x in labels], dtype=np.int64)
    src = np.unique(lab[pairs[:, 0]])
    dist = shortest_path(graph, directed=False, unweighted=True, indices=src)
    row = {s: k for k, s in enumerate(src)}
    return np.array([dist[row[lab[i]], lab[j]] for i, j in pairs], dtype=float)


def topology_scores(
    labels: Sequence[Hashable],
    edges: Iterable[tuple[Hashable, Hashable]],
    pairs: NDArray[np.int64],
    *,
    max_hops: int = 1,
) -> TopologyScores:
    """N_t, N_s, S_c (eq. 13) and the topological error of one segmentation ``labels`` with region graph ``edges``."""
    hops = hop_distances(labels, list(edges), pairs)
    n_t = len(pairs)
    n_s = int(np.sum(hops == 0))
    far = int(np.sum(hops > max_hops))
    return TopologyScores(
        close_pairs=n_t,
        same_region=n_s,
        far_pairs=far,
        compactness=n_s / n_t if n_t else None,
        topological_error=far / n_t if n_t else None,
    )
