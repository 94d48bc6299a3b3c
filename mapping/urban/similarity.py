"""Similarity of descriptors: L2-score (eq. 1), SAD (eq. 4), Jaccard (eq. 5), vectorised.

Each measure first maps D_v to the vectors it compares (:func:`prepare`), then scores in [0, 1]:
- ``l2``: W = 1 − 0.5·‖ā − b̄‖₂ on L2-normalised vectors (eq. 1, exactly).
- ``sad``: S = 1 − 0.5·Σ|ā − b̄| on L1-normalised vectors. Deviation: eq. 4 on raw distances in
  metres is negative for almost every pair, and modularity needs non-negative weights. With L1-unit
  non-negative vectors Σ|ā − b̄| ≤ 2, so the 0.5 (the same factor as eq. 1) keeps S in [0, 1].
- ``jaccard``: |A ∩ B| / |A ∪ B| of the sets of non-zero entries of D_v (eq. 5, the paper's
  "binary form"); two empty descriptors score 1.
A frame with no entity keeps the zero vector: it scores 0.5 (l2, sad) against any non-empty frame.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

SimilarityName = Literal["l2", "sad", "jaccard"]


def prepare(descriptors: np.ndarray, similarity: SimilarityName) -> np.ndarray:
    """(N, d) D_v -> (N, d) float32 vectors the measure compares (unit L2, unit L1 or binary)."""
    x = np.asarray(descriptors, np.float32)
    if similarity == "jaccard":
        return (x != 0).astype(np.float32)
    norm = np.linalg.norm(x, axis=1) if similarity == "l2" else np.abs(x).sum(axis=1)
    return x / np.where(norm > 0, norm, 1.0)[:, None].astype(np.float32)


def pairwise(a: np.ndarray, b: np.ndarray, similarity: SimilarityName) -> np.ndarray:
    """(na, nb) similarities between prepared row sets ``a`` and ``b`` (the paper's matrix M when a is b)."""
    if similarity == "l2":
        # float64: the expansion ‖a‖² + ‖b‖² − 2a·b cancels badly in float32 for near-duplicates.
        a, b = a.astype(np.float64), b.astype(np.float64)
        sq = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * (a @ b.T)
        return (1.0 - 0.5 * np.sqrt(np.maximum(sq, 0.0))).astype(np.float32)
    if similarity == "sad":
        from scipy.spatial.distance import cdist

        return (1.0 - 0.5 * cdist(a, b, "cityblock")).clip(0.0, 1.0).astype(np.float32)
    inter = a @ b.T
    union = a.sum(1)[:, None] + b.sum(1)[None, :] - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 1.0).astype(np.float32)


def pair_scores(x: np.ndarray, i: np.ndarray, j: np.ndarray, similarity: SimilarityName) -> np.ndarray:
    """Similarities of the pairs (i[n], j[n]) of prepared rows ``x``, chunked to bound memory."""
    out = np.empty(len(i), np.float64)
    step = max(1, 4_000_000 // max(x.shape[1], 1))
    for s in range(0, len(i), step):
        a, b = x[i[s : s + step]], x[j[s : s + step]]
        if similarity == "l2":
            out[s : s + step] = 1.0 - 0.5 * np.linalg.norm(a - b, axis=1)
        elif similarity == "sad":
            out[s : s + step] = np.clip(1.0 - 0.5 * np.abs(a - b).sum(1), 0.0, 1.0)
        else:
            inter = (a * b).sum(1)
            union = a.sum(1) + b.sum(1) - inter
            out[s : s + step] = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 1.0)
    return out


def l2_score(a: np.ndarray, b: np.ndarray) -> float:
    """Eq. 1 for two raw descriptors."""
    pa, pb = prepare(np.stack([a, b]), "l2")
    return float(1.0 - 0.5 * np.linalg.norm(pa - pb))


def sad_score(a: np.ndarray, b: np.ndarray) -> float:
    """Eq. 4 (normalised as above) for two raw descriptors."""
    pa, pb = prepare(np.stack([a, b]), "sad")
    return float(np.clip(1.0 - 0.5 * np.abs(pa - pb).sum(), 0.0, 1.0))


def jaccard_score(a: np.ndarray, b: np.ndarray) -> float:
    """Eq. 5 for two raw descriptors."""
    sa, sb = np.asarray(a) != 0, np.asarray(b) != 0
    union = np.count_nonzero(sa | sb)
    return 1.0 if union == 0 else float(np.count_nonzero(sa & sb) / union)
