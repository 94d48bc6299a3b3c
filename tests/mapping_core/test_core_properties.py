"""Property-based checks (hypothesis) of the overlap matrix, the normalised cut and g2o I/O."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mapping.filter.laser_overlap import overlap_similarity
from mapping.filter.regions import bisect, ncut_value
from mapping.geometry import compose
from mapping.io.g2o import G2OEdge, G2OGraph, read_g2o, write_g2o

seeds = st.integers(min_value=0, max_value=2**32 - 1)


@settings(max_examples=30, deadline=None)
@given(seed=seeds, k=st.integers(min_value=1, max_value=6))
def test_overlap_is_symmetric_bounded_and_gauge_invariant(seed, k):
    rng = np.random.default_rng(seed)
    pts = [rng.uniform(-3, 3, (int(rng.integers(0, 40)), 2)) for _ in range(k)]
    poses = np.column_stack([rng.uniform(-2, 2, (k, 2)), rng.uniform(-np.pi, np.pi, k)])
    s = overlap_similarity(pts, poses, radius=0.3)
    assert np.array_equal(s, s.T) and np.all(np.diag(s) == 1.0)
    assert ((s >= 0) & (s <= 1)).all()
    moved = compose(np.array([1.5, -0.7, 0.9]), poses)
    assert np.allclose(overlap_similarity(pts, moved, radius=0.3), s, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(seed=seeds, k=st.integers(min_value=2, max_value=12), sparsity=st.floats(0.0, 0.9))
def test_bisection_labels_and_ncut_are_consistent(seed, k, sparsity):
    rng = np.random.default_rng(seed)
    w = rng.uniform(0, 1, (k, k)) * (rng.uniform(0, 1, (k, k)) > sparsity)
    w = 0.5 * (w + w.T)
    b = bisect(w)
    assert b.labels.shape == (k,) and b.labels[-1]
    assert 0 < b.labels.sum() < k or b.ncut == float("inf")
    assert 0.0 <= b.ncut <= 2.0 + 1e-9
    assert np.isclose(b.ncut, ncut_value(w, b.labels))


@settings(max_examples=20, deadline=None)
@given(seed=seeds, n=st.integers(min_value=1, max_value=8))
def test_g2o_round_trip_any_values(tmp_path_factory, seed, n):
    rng = np.random.default_rng(seed)
    g = G2OGraph(vertices={int(i): rng.normal(scale=1e3, size=3) for i in rng.choice(10_000, n, replace=False)})
    ids = sorted(g.vertices)
    for a, b in zip(ids, ids[1:]):
        m = rng.normal(size=(3, 3))
        g.edges.append(G2OEdge(a, b, rng.normal(size=3), m @ m.T + 1e-3 * np.eye(3)))
    p = tmp_path_factory.mktemp("g2o") / "x.g2o"
    write_g2o(p, g)
    back = read_g2o(p)
    assert all(np.array_equal(back.vertices[i], g.vertices[i]) for i in ids)
    assert all(np.array_equal(e.information, f.information) for e, f in zip(g.edges, back.edges))
