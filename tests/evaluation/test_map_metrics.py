"""ICRA 2014 §V metrics: oracle and one-region maps, and hand-computed small cases."""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np
import pytest

from mapping.errors import InputError
from mapping.evaluation import close_pairs, evaluate_map, topology_scores
from mapping.evaluation.node_truth import truth_region_edges
from mapping.evaluation.segmentation_metrics import best_jaccard, best_matches, mean_by_category
from mapping.evaluation.semantic_metrics import cosine_to_one_hot, semantic_accuracy
from mapping.io.truth import Truth, TruthRecord
from mapping.semantic_map import SemanticMap

UNIFORM = {c: 1 / 6 for c in ("conference_room", "elevator_lobby", "hallway", "lab", "lounge", "office")}


def test_close_pairs_are_strictly_closer_than_the_distance() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.0], [0.0, 0.999], [5.0, 5.0]])
    assert close_pairs(pts).tolist() == [[0, 2], [0, 3], [1, 2]]  # (0, 1) is exactly 1 m: not close
    assert close_pairs(pts, distance=1.0 + 1e-9).tolist() == [[0, 1], [0, 2], [0, 3], [1, 2]]


def test_close_pairs_consecutive_option() -> None:
    pts = np.array([[0.0, 0.0], [0.5, 0.0], [0.9, 0.0], [0.2, 0.1]])
    assert close_pairs(pts).tolist() == [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]
    assert close_pairs(pts, include_consecutive=False).tolist() == [[0, 2], [0, 3], [1, 3]]


def test_topology_scores_hand_case() -> None:
    # Region chain A - B - C, D isolated. Pairs: same, 1 hop, 2 hops, unreachable.
    labels = ["A", "A", "B", "C", "D"]
    pairs = np.array([[0, 1], [0, 2], [0, 3], [0, 4]])
    s = topology_scores(labels, [("A", "B"), ("B", "C")], pairs)
    assert (s.close_pairs, s.same_region, s.far_pairs) == (4, 1, 2)
    assert s.compactness == 0.25 and s.topological_error == 0.5
    assert topology_scores(labels, [], np.zeros((0, 2), dtype=np.int64)).compactness is None


def test_jaccard_hand_case() -> None:
    # g = {0,1,2}, h = {3,4}; map regions 1 = {0,1}, 2 = {2,3,4}.
    true, mapped = ["g", "g", "g", "h", "h"], [1, 1, 2, 2, 2]
    assert best_jaccard(true, mapped) == {"g": 2 / 3, "h": 2 / 3}
    assert best_matches(true, mapped)["h"].region == 2
    assert mean_by_category({"g": 0.5, "h": 1.0, "k": 0.0}, {"g": "office", "h": "office", "k": "lab"}) == {
        "lab": 0.0,
        "office": 0.75,
    }


def test_cosine_hand_case() -> None:
    assert cosine_to_one_hot({"office": 0.75, "lab": 0.25}, "office") == pytest.approx(3 / np.sqrt(10))
    assert cosine_to_one_hot(UNIFORM, "lab") == pytest.approx(1 / np.sqrt(6))
    assert cosine_to_one_hot({"office": 1.0}, "lab") == 0.0
    acc = semantic_accuracy(["g", "g"], ["office", "office"], [{"office": 1.0}, {"office": 0.75, "lab": 0.25}])
    assert acc["g"] == pytest.approx((1 + 3 / np.sqrt(10)) / 2)


def _brute_force(truth: Truth, m: SemanticMap, labels: Callable[[int, TruthRecord], object]) -> tuple[int, int]:
    recs = [truth.at(n.t) for n in sorted(m.nodes, key=lambda n: n.t)]
    n_t = n_s = 0
    for (i, a), (j, b) in itertools.combinations(enumerate(recs), 2):
        if np.hypot(a.x - b.x, a.y - b.y) < 1.0:
            n_t += 1
            n_s += labels(i, a) == labels(j, b)
    return n_t, n_s


def test_oracle_map_scores_perfectly_and_matches_the_ceiling(truth: Truth, make_oracle) -> None:  # type: ignore[no-untyped-def]
    m = make_oracle(truth)
    r = evaluate_map(m, truth)
    assert r.topology.topological_error == 0.0
    assert r.topology == r.ceiling
    assert r.segmentation_accuracy == 1.0 and r.semantic_accuracy == 1.0
    assert all(c.segmentation_accuracy == 1.0 and c.semantic_accuracy == 1.0 for c in r.by_category)
    assert [c.category for c in r.by_category] == ["hallway", "lab", "office"]
    assert [(c.category, c.regions) for c in r.by_category] == [("hallway", 1), ("lab", 1), ("office", 2)]
    # The ceiling S_c is 1 minus the share of close pairs straddling a true boundary (brute force).
    n_t, n_s = _brute_force(truth, m, lambda i, rec: rec.region)
    assert (r.ceiling.close_pairs, r.ceiling.same_region) == (n_t, n_s)
    assert n_t > n_s  # this tour has close pairs across doorways, so its ceiling is below 1


def test_ceiling_is_one_when_no_close_pair_straddles_a_boundary(make_oracle) -> None:  # type: ignore[no-untyped-def]
    # Out and back in office O1 (x < 3), then out and back in office O2: revisits make close pairs,
    # none of them across the boundary.
    xs = [0.0, 1.2, 2.4, 1.3, 0.1, 3.6, 4.8, 6.0, 4.9]
    recs = [
        TruthRecord(t=float(k), x=x, y=0.0, theta=0.0, region="O1" if x < 3 else "O2", category="office")
        for k, x in enumerate(xs)
    ]
    truth = Truth(recs)
    r = evaluate_map(make_oracle(truth), truth)
    assert (r.ceiling.close_pairs, r.ceiling.same_region) == (3, 3)
    assert r.ceiling.compactness == 1.0 and r.topology.compactness == 1.0
    assert r.topology.topological_error == 0.0


def test_one_region_map_is_compact_but_poorly_segmented(truth: Truth, nodes_of, make_map) -> None:  # type: ignore[no-untyped-def]
    nodes = nodes_of(truth)
    m = make_map(nodes, [0] * len(nodes), {0: UNIFORM}, [])
    r = evaluate_map(m, truth)
    assert r.topology.compactness == 1.0 and r.topology.topological_error == 0.0
    sizes = {g.region: g.nodes for g in r.by_region}
    for g in r.by_region:
        assert g.segmentation_accuracy == pytest.approx(sizes[g.region] / len(nodes))
        assert g.semantic_accuracy == pytest.approx(1 / np.sqrt(6))
    assert r.segmentation_accuracy < 0.35


def test_over_segmented_map_without_edges_has_topological_errors(truth: Truth, nodes_of, make_map) -> None:  # type: ignore[no-untyped-def]
    # One region per node and no region edges: every close pair is unreachable.
    nodes = nodes_of(truth)
    m = make_map(nodes, list(range(len(nodes))), {i: UNIFORM for i in range(len(nodes))}, [])
    r = evaluate_map(m, truth)
    assert r.topology.compactness == 0.0 and r.topology.topological_error == 1.0
    # With the node chain as region edges, only pairs of consecutive nodes are within one hop.
    chain = [(i, i + 1) for i in range(len(nodes) - 1)]
    r2 = evaluate_map(make_map(nodes, list(range(len(nodes))), {i: UNIFORM for i in range(len(nodes))}, chain), truth)
    n_t, _ = _brute_force(truth, m, lambda i, rec: i)
    n_consecutive = sum(1 for a, b in zip(nodes, nodes[1:], strict=False) if np.hypot(a.x - b.x, a.y - b.y) < 1.0)
    assert r2.topology.far_pairs == n_t - n_consecutive


def test_small_hand_computed_map() -> None:
    # Four nodes on a line 0.6 m apart: rooms A = {0, 1} (office), B = {2, 3} (hallway).
    recs = [
        TruthRecord(
            t=float(k),
            x=0.6 * k,
            y=0.0,
            theta=0.0,
            region="A" if k < 2 else "B",
            category="office" if k < 2 else "hallway",
        )
        for k in range(4)
    ]
    truth = Truth(recs)
    assert truth_region_edges(truth) == [("A", "B")]
    doc = {
        "provenance": {"version": "t", "seed": 0, "particles": 1, "config": {}, "input": "sha256:" + "0" * 64},
        # Map: region 0 = {0}, region 1 = {1, 2, 3}; no region edges.
        "nodes": [
            {"id": k, "t": float(k), "pose": [0.6 * k, 0.0, 0.0], "region": 0 if k == 0 else 1} for k in range(4)
        ],
        "regions": [
            {"id": 0, "nodes": [0], "category": {"office": 1.0, "hallway": 0.0}, "labels": {"office": 1.0}},
            {"id": 1, "nodes": [1, 2, 3], "category": {"office": 0.5, "hallway": 0.5}, "labels": {"hall": 1.0}},
        ],
        "region_edges": [],
        "particles": [{"id": 0, "weight": 1.0, "log_weight": 0.0, "regions": 2}],
    }
    r = evaluate_map(SemanticMap.from_dict(doc), truth)
    # Close pairs (< 1 m): (0,1), (1,2), (2,3). Same map region: (1,2), (2,3). (0,1): unreachable.
    assert (r.topology.close_pairs, r.topology.same_region, r.topology.far_pairs) == (3, 2, 1)
    assert r.topology.compactness == pytest.approx(2 / 3)
    assert r.topology.topological_error == pytest.approx(1 / 3)
    # Ceiling: (0,1), (2,3) same true region; (1,2) one hop: S_c = 2/3, error 0.
    assert r.ceiling.compactness == pytest.approx(2 / 3) and r.ceiling.topological_error == 0.0
    # Jaccard: A = {0,1} vs region 0 {0}: 1/2, vs region 1: 1/4 -> 1/2. B = {2,3} vs region 1: 2/3.
    by = {g.region: g for g in r.by_region}
    assert by["A"].segmentation_accuracy == 0.5 and by["A"].best_region == 0
    assert by["B"].segmentation_accuracy == pytest.approx(2 / 3)
    # Semantic: A: node 0 -> 1, node 1 -> 0.5/sqrt(0.5); B: both 0.5/sqrt(0.5) = 1/sqrt(2).
    assert by["A"].semantic_accuracy == pytest.approx((1 + 1 / np.sqrt(2)) / 2)
    assert by["B"].semantic_accuracy == pytest.approx(1 / np.sqrt(2))
    assert r.segmentation_accuracy == pytest.approx((0.5 + 2 / 3) / 2)
    cats = {c.category: c for c in r.by_category}
    assert cats["office"].segmentation_accuracy == 0.5 and cats["hallway"].nodes == 2
    # Pairs touching an office node: (0,1) and (1,2).
    assert cats["office"].topology.close_pairs == 2 and cats["office"].topology.far_pairs == 1


def test_map_from_another_tour_is_rejected(truth: Truth, make_oracle) -> None:  # type: ignore[no-untyped-def]
    m = make_oracle(truth)
    late = Truth([r.model_copy(update={"t": r.t + 1000.0}) for r in truth.records])
    with pytest.raises(InputError, match=r"map\.json: nodes\[0\]\.t: no truth record within 0\.5 s of t=100\.0"):
        evaluate_map(m, late, source="map.json")
