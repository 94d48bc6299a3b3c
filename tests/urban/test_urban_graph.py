"""Similarity graphs: the faiss IVF path agrees with exact search; kNN ∪ window structure; properties."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mapping.urban.descriptors import SlotFeatures, descriptors
from mapping.urban.similarity import pairwise, prepare
import pytest

from mapping.urban.communities import Partition, choose_resolution, modularity
from mapping.urban.similarity_graph import SimilarityGraph, dense_graph, knn_graph, revisit_edges, weight_temporal


def clustered(n: int, d: int, rng: np.random.Generator) -> np.ndarray:
    centres = rng.random((8, d)) * (rng.random((8, d)) < 0.3)
    return np.abs(centres[rng.integers(0, 8, n)] + 0.05 * rng.normal(size=(n, d)))


def edge_set(g) -> set[tuple[int, int]]:
    return {(int(a), int(b)) for a, b in g.edges}


def test_faiss_ivf_neighbours_match_exact_search() -> None:
    x = prepare(clustered(3000, 64, np.random.default_rng(0)), "l2")
    exact = knn_graph(x, "l2", k=10, window=0, exact_max=10**6)
    approx = knn_graph(x, "l2", k=10, window=0, exact_max=100, seed=0, large="faiss")
    e, a = edge_set(exact), edge_set(approx)
    # Both hold every frame's 10 neighbours (deduplicated undirected); recall of the exact edges:
    assert len(e & a) / len(e) > 0.9
    np.testing.assert_allclose(approx.weights, 1 - 0.5 * np.linalg.norm(x[approx.edges[:, 0]] - x[approx.edges[:, 1]],
                                                                         axis=1), atol=1e-5)  # fmt: skip


def test_knn_graph_has_window_edges_and_positive_exact_weights() -> None:
    x = prepare(clustered(200, 16, np.random.default_rng(1)), "sad")
    g = knn_graph(x, "sad", k=5, window=3)
    e = edge_set(g)
    assert all((i, i + s) in e for i in range(197) for s in (1, 2, 3))
    assert np.all(g.edges[:, 0] < g.edges[:, 1]) and np.all(g.weights > 0) and np.all(g.weights <= 1)
    m = pairwise(x, x, "sad")
    np.testing.assert_allclose(g.weights, m[g.edges[:, 0], g.edges[:, 1]], atol=1e-5)
    degree = np.bincount(g.edges.ravel(), minlength=200)
    assert degree.min() >= 5


def test_dense_graph_is_the_paper_matrix() -> None:
    x = prepare(clustered(40, 8, np.random.default_rng(2)), "l2")
    g = dense_graph(x, "l2")
    assert len(g.weights) == 40 * 39 // 2
    m = pairwise(x, x, "l2")
    np.testing.assert_allclose(g.weights, m[g.edges[:, 0], g.edges[:, 1]], atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 6))
def test_descriptor_structure(seed: int, k_half: int) -> None:
    rng = np.random.default_rng(seed)
    k = 2 * k_half
    presence = rng.random((5, k)) < 0.6
    side = np.where(presence, rng.integers(1, 3, (5, k)), 0).astype(np.int8)
    pts = rng.normal(0, 10, (5, k, 3)).astype(np.float32)
    s = SlotFeatures(presence, side, pts)
    iu = np.triu_indices(k)
    for case in ("case1", "case2", "case3", "case4"):
        d = descriptors(s, case=case)  # type: ignore[arg-type]
        assert d.shape == (5, k * (k + 1) // 2) and np.all(d >= 0)
        both = presence[:, iu[0]] & presence[:, iu[1]]
        diag = iu[0] == iu[1]
        # An entry is non-zero only where its entities exist, and every present pair has an edge.
        assert np.all((d != 0) <= both)
        assert np.all(d[:, ~diag][both[:, ~diag]] > 0)
    c2 = descriptors(s, case="case2")
    np.testing.assert_array_equal(c2[:, diag], side)
    a, b = iu[0][~diag], iu[1][~diag]
    np.testing.assert_allclose(c2[:, ~diag][both[:, ~diag]],
                               np.maximum(np.linalg.norm(pts[:, a] - pts[:, b], axis=2), 1e-3)[both[:, ~diag]],
                               rtol=1e-5)  # fmt: skip


def test_knn_exclusion_links_only_other_visits() -> None:
    """With ``exclude`` = E each frame's kNN edges go to its k most similar frames beyond ±E (brute force),
    and the only edges within ±E are the temporal window's; the keyframe search keeps the same rule."""
    rng = np.random.default_rng(3)
    x = prepare(np.abs(rng.normal(size=(220, 20))).astype(np.float32), "l2")
    k, window, exclude = 5, 3, 30
    g = knn_graph(x, "l2", k=k, window=window, exclude=exclude)
    edges = {tuple(e) for e in g.edges.tolist()}
    near = {e for e in edges if e[1] - e[0] <= exclude}
    assert near == {(i, i + s) for i in range(220) for s in range(1, window + 1) if i + s < 220}
    s = pairwise(x, x, "l2")
    i = np.arange(220)
    s[np.abs(i[:, None] - i[None, :]) <= exclude] = -np.inf
    for r in range(220):
        want = set(np.argsort(-s[r], kind="stable")[:k].tolist())
        got = {b if a == r else a for a, b in edges if r in (a, b) and abs(a - b) > exclude}
        assert want <= got, (r, want, got)
    # Keyframe search (above exact_max): no kNN edge within ±E either.
    g2 = knn_graph(x, "l2", k=k, window=window, exclude=exclude, exact_max=100, keyframes=50)
    assert {tuple(e) for e in g2.edges.tolist() if e[1] - e[0] <= exclude} == near


def test_descriptor_smoothing_is_a_moving_mean() -> None:
    from mapping.urban.descriptors import smooth_along_route

    d = np.arange(12, dtype=np.float32).reshape(6, 2)
    out = smooth_along_route(d, 1)
    np.testing.assert_allclose(out[0], d[:2].mean(0))
    np.testing.assert_allclose(out[3], d[2:5].mean(0))
    np.testing.assert_allclose(out[5], d[4:6].mean(0))
    assert smooth_along_route(d, 0) is d


def revisit_route_graph(temporal: float = 1.0) -> SimilarityGraph:
    """12 frames in four stretches S1 S2 S3 S4 of 3 frames; S3 revisits S1's area and S4 S2's: a chain of
    route edges (weight ``temporal``) and three descriptor links between each stretch and its revisit."""
    chain = [(i, i + 1) for i in range(11)]
    links = [(i, i + 6) for i in range(6)]
    return SimilarityGraph(12, np.array(chain + links), np.array([temporal] * 11 + [1.0] * 6), "knn")


def test_weight_temporal_scales_only_edges_inside_the_window() -> None:
    g = SimilarityGraph(4, np.array([[0, 1], [0, 3], [1, 2], [1, 3]]), np.array([0.5, 0.25, 0.75, 1.0]), "knn")
    w = weight_temporal(g, window=1, weight=4.0)
    np.testing.assert_array_equal(w.edges, g.edges)
    np.testing.assert_allclose(w.weights, [2.0, 0.25, 3.0, 1.0])
    np.testing.assert_allclose(weight_temporal(g, window=2, weight=3.0).weights, [1.5, 0.25, 2.25, 3.0])
    assert weight_temporal(g, window=1, weight=1.0) is g
    far = revisit_edges(g, window=1)
    assert far.edges.tolist() == [[0, 3], [1, 3]] and far.weights.tolist() == [0.25, 1.0]


def test_revisit_modularity_prefers_the_partition_joining_revisits() -> None:
    g = weight_temporal(revisit_route_graph(), window=1, weight=4.0)
    stretches = np.repeat([0, 1, 2, 3], 3)
    areas = np.tile(np.repeat([0, 1], 3), 2)
    parts = [Partition(m, 0.0, r, 0, np.ones(12)) for m, r in ((stretches, 1.0), (areas, 0.5))]
    full, far = g.to_igraph(), revisit_edges(g, window=1).to_igraph()
    # Whole graph: route contiguity dominates, cutting the route into its stretches scores higher.
    # m = 11·4 + 6 = 50; stretches hold 32 of it, degrees 23, 27, 27, 23; the two areas hold 38, degrees 50, 50.
    assert modularity(full, stretches) == pytest.approx(32 / 50 - 2 * (0.23**2 + 0.27**2))
    assert modularity(full, areas) == pytest.approx(38 / 50 - 0.5)
    assert choose_resolution(parts, g=full) is parts[0]
    # Revisit edges only: each area holds all its links (Q = 1 - 2·(1/2)²), a stretch holds none (Q = -4·(1/4)²).
    assert modularity(far, areas) == pytest.approx(0.5)
    assert modularity(far, stretches) == pytest.approx(-0.25)
    assert choose_resolution(parts, g=far) is parts[1]


def test_default_sweep_joins_the_revisits_of_a_hand_made_route() -> None:
    from mapping.config import UrbanConfig
    from mapping.urban.pipeline import communities_of_graph

    g = revisit_route_graph(temporal=0.5)  # route edges weigh 4 · 0.5 = 2 after the default temporal_weight
    joined, _ = communities_of_graph(g, cfg=UrbanConfig(temporal_window=1))
    assert joined.membership.tolist() == [0, 0, 0, 1, 1, 1, 0, 0, 0, 1, 1, 1]
    plain, _ = communities_of_graph(g, cfg=UrbanConfig(temporal_window=1, resolution_rule="modularity", temporal_weight=4))
    assert plain.membership.tolist() == [0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3]  # the plain rule keeps the stretches


def test_route_edge_weight_default_goes_with_the_revisit_rule() -> None:
    from mapping.config import UrbanConfig

    assert UrbanConfig().route_edge_weight == 4.0
    assert UrbanConfig(resolution=1.0).route_edge_weight == 1.0  # a fixed γ: the plain similarity graph
    assert UrbanConfig(resolution_rule="modularity").route_edge_weight == 1.0  # the paper's rule
    assert UrbanConfig(resolution=1.0, temporal_weight=2.5).route_edge_weight == 2.5
