"""Descriptor Cases 1-4 on a two-entity scene with exact expected vectors, and the three similarities."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.urban.classes import ClassTable
from mapping.urban.descriptors import descriptor_matrix, descriptors, frame_slots
from mapping.urban.entities import Entity
from mapping.urban.similarity import jaccard_score, l2_score, pair_scores, pairwise, prepare, sad_score

TABLE = ClassTable(names=("building", "road"), unlabelled=255)  # k = 4 slots: b0 b1 r0 r1


def two_entity_slots():
    empty = np.zeros(0, np.int64)
    ents = [Entity(0, 0, "left", 100, 0.0, 0.0, empty, empty), Entity(1, 0, "right", 100, 0.0, 0.0, empty, empty)]
    pts = np.array([[-3.0, 0.0, 4.0], [0.0, 0.0, 4.0]])  # 3 m apart; 5 m and 4 m from the camera
    return frame_slots(ents, pts, entity_classes=TABLE.entity_classes, max_per_class=2)


# Upper-triangle order of a 4x4 matrix: (0,0) (0,1) (0,2) (0,3) (1,1) (1,2) (1,3) (2,2) (2,3) (3,3)
@pytest.mark.parametrize(
    "case, expected",
    [
        ("case1", [1, 0, 1, 0, 0, 0, 0, 1, 0, 0]),
        ("case2", [1, 0, 3, 0, 0, 0, 0, 2, 0, 0]),  # left = 1, right = 2 on the diagonal
        ("case3", [0, 0, 3, 0, 0, 0, 0, 0, 0, 0]),
        ("case4", [5, 0, 3, 0, 0, 0, 0, 4, 0, 0]),  # camera-to-entity ranges on the diagonal
    ],
)
def test_cases_exact(case: str, expected: list[float]) -> None:
    d = descriptors(two_entity_slots(), case=case)  # type: ignore[arg-type]
    assert d.shape == (1, 10)
    np.testing.assert_allclose(d[0], expected, atol=1e-6)


def test_matrix_is_upper_triangular_with_sides_on_the_diagonal() -> None:
    m = descriptor_matrix(descriptors(two_entity_slots(), case="case2")[0], 4)
    assert m[0, 0] == 1 and m[2, 2] == 2 and m[0, 2] == 3 and m[2, 0] == 0
    assert np.count_nonzero(m) == 3  # sparse: absent slots stay 0


def test_l2_score_eq1() -> None:
    a, b = np.array([3.0, 4.0, 0.0]), np.array([0.0, 0.0, 2.0])
    assert l2_score(a, a * 7) == pytest.approx(1.0)  # scale-free (L2-normalised)
    assert l2_score(a, b) == pytest.approx(1 - 0.5 * np.sqrt(2))  # orthogonal unit vectors
    assert l2_score(np.array([1.0, 0]), np.array([1.0, 1.0])) == pytest.approx(1 - 0.5 * np.sqrt(2 - np.sqrt(2)))


def test_sad_normalised_to_unit_interval() -> None:
    a, b = np.array([1.0, 1.0, 0.0, 0.0]), np.array([0.0, 1.0, 1.0, 0.0])
    assert sad_score(a, b) == pytest.approx(0.5)  # |.5-0|+|.5-.5|+|0-.5| = 1 -> 1 - 0.5
    assert sad_score(a, np.array([0.0, 0.0, 5.0, 5.0])) == pytest.approx(0.0)  # disjoint: the floor
    assert sad_score(a, 3 * a) == pytest.approx(1.0)
    # Raw eq. 4 would give 1 - 4 = -3 here; the normalised score stays non-negative for modularity.


def test_jaccard_eq5() -> None:
    a, b = np.array([1.0, 2.0, 3.0, 0.0]), np.array([0.0, 9.0, 1.0, 4.0])
    assert jaccard_score(a, b) == pytest.approx(2 / 4)
    assert jaccard_score(np.zeros(3), np.zeros(3)) == 1.0


@pytest.mark.parametrize("sim", ["l2", "sad", "jaccard"])
def test_matrix_and_pairs_agree_and_are_bounded(sim: str) -> None:
    rng = np.random.default_rng(3)
    raw = rng.random((30, 12)) * (rng.random((30, 12)) < 0.5)
    x = prepare(raw, sim)  # type: ignore[arg-type]
    m = pairwise(x, x, sim)  # type: ignore[arg-type]
    i, j = np.triu_indices(30, 1)
    np.testing.assert_allclose(m[i, j], pair_scores(x, i, j, sim), atol=1e-5)  # type: ignore[arg-type]
    assert m.min() >= 0.0 and m.max() <= 1.0 + 1e-6
    np.testing.assert_allclose(np.diag(m), 1.0, atol=1e-5)
    one = {"l2": l2_score, "sad": sad_score, "jaccard": jaccard_score}[sim]
    assert m[2, 7] == pytest.approx(one(raw[2], raw[7]), abs=1e-5)
