"""Graph-inspired descriptors D_s / D_v (Urban-paper §3.1, Algorithm 1, §4.2 Cases 1-4).

Node slots: ``k = 2·(number of classes)`` (at most two entities per class, slot = class·2 + j with a
class's entities ordered left to right). D_s is upper triangular as Algorithm 1 fills it, so D_v keeps
the ``k(k+1)/2`` upper-triangle entries (the zeros below add nothing to any norm).

Deviations from Algorithm 1, each because the paper's text and pseudocode disagree (docs/urban.md):
- The inner loop starts at ``t2 = t1 + 1``: starting at ``t1`` would overwrite the diagonal with
  ``‖c − c‖ = 0`` and make Case 2 identical to Case 3.
- Sides are encoded left = 1, right = 2 and absent = 0: with the paper's left = 0 a left entity would
  be indistinguishable from a missing one in a sparse matrix.
- An edge between two present entities whose centroids coincide gets 1 mm, so it stays "present".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from mapping.urban.entities import Entity

DescriptorCase = Literal["case1", "case2", "case3", "case4"]
LEFT, RIGHT = 1, 2
_MIN_EDGE = 1e-3


@dataclass(frozen=True)
class SlotFeatures:
    """Per-frame entity slots: ``presence`` (N, k) bool, ``side`` (N, k) int8 (0/1/2), ``points`` (N, k, 3)."""

    presence: np.ndarray
    side: np.ndarray
    points: np.ndarray

    @property
    def k(self) -> int:
        return int(self.presence.shape[1])

    def __len__(self) -> int:
        return int(self.presence.shape[0])

    @staticmethod
    def stack(items: list[SlotFeatures]) -> SlotFeatures:
        return SlotFeatures(
            np.concatenate([i.presence for i in items]),
            np.concatenate([i.side for i in items]),
            np.concatenate([i.points for i in items]),
        )


def frame_slots(
    entities: list[Entity], points: np.ndarray, *, entity_classes: tuple[int, ...], max_per_class: int = 2
) -> SlotFeatures:
    """One frame's entities and (E, 3) centroids into the fixed slot layout (a batch of one)."""
    k = len(entity_classes) * max_per_class
    pos = {c: i for i, c in enumerate(entity_classes)}
    presence = np.zeros((1, k), bool)
    side = np.zeros((1, k), np.int8)
    pts = np.zeros((1, k, 3), np.float32)
    for e, p in zip(entities, points):
        if e.cls not in pos or e.slot >= max_per_class:
            continue
        s = pos[e.cls] * max_per_class + e.slot
        presence[0, s] = True
        side[0, s] = LEFT if e.side == "left" else RIGHT
        pts[0, s] = p
    return SlotFeatures(presence, side, pts)


def descriptor_length(k: int) -> int:
    return k * (k + 1) // 2


def descriptors(slots: SlotFeatures, *, case: DescriptorCase, chunk: int = 8192) -> np.ndarray:
    """(N, k(k+1)/2) float32 D_v of every frame, vectorised over frames (chunked to bound memory).

    Case 1: diagonal = existence, edge = 1 when both entities exist (no metric, no side).
    Case 2: diagonal = side (left 1 / right 2), edge = Euclidean distance between centroids (§3.1).
    Case 3: Case 2 with a zero diagonal (no topology).
    Case 4: camera at the origin: diagonal = camera-to-entity distance, edge = entity distance.
    """
    k = slots.k
    iu, ju = np.triu_indices(k, 1)
    diag = np.arange(k)
    # Positions of the diagonal and of the strict upper triangle inside the row-major triu vector.
    tri_i, tri_j = np.triu_indices(k)
    flat = {(int(a), int(b)): n for n, (a, b) in enumerate(zip(tri_i, tri_j))}
    diag_pos = np.array([flat[(d, d)] for d in diag])
    off_pos = np.array([flat[(int(a), int(b))] for a, b in zip(iu, ju)])
    n = len(slots)
    out = np.zeros((n, descriptor_length(k)), np.float32)
    for s in range(0, n, chunk):
        pres = slots.presence[s : s + chunk]
        both = pres[:, iu] & pres[:, ju]
        if case == "case1":
            out[s : s + chunk, diag_pos] = pres
            out[s : s + chunk, off_pos] = both
            continue
        pts = slots.points[s : s + chunk].astype(np.float32)
        dist = np.linalg.norm(pts[:, iu] - pts[:, ju], axis=2)
        out[s : s + chunk, off_pos] = np.where(both, np.maximum(dist, _MIN_EDGE), 0.0)
        if case == "case2":
            out[s : s + chunk, diag_pos] = slots.side[s : s + chunk]
        elif case == "case4":
            rng = np.linalg.norm(pts, axis=2)
            out[s : s + chunk, diag_pos] = np.where(pres, np.maximum(rng, _MIN_EDGE), 0.0)
    return out


def descriptor_matrix(vector: np.ndarray, k: int) -> np.ndarray:
    """The (k, k) upper-triangular D_s of one D_v (for display and tests)."""
    m = np.zeros((k, k), np.float32)
    m[np.triu_indices(k)] = vector
    return m


def smooth_along_route(desc: np.ndarray, window: int) -> np.ndarray:
    """(N, d) descriptors averaged over ±``window`` frames along the route (fewer at its ends), by
    cumulative sums; ``window`` = 0 returns them unchanged. Not in the paper: a frame then stands for
    its stretch of street (docs/urban.md, CamVid)."""
    if window <= 0 or len(desc) == 0:
        return desc
    c = np.cumsum(np.vstack([np.zeros((1, desc.shape[1])), desc.astype(np.float64)]), axis=0)
    i = np.arange(len(desc))
    lo, hi = np.maximum(0, i - window), np.minimum(len(desc), i + window + 1)
    return ((c[hi] - c[lo]) / (hi - lo)[:, None]).astype(np.float32)
