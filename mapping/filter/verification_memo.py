"""Submap verdicts remembered by the bytes of their inputs (:class:`mapping.filter.closure_submaps.SubmapVerifier`).

A verdict is a pure function of the two local submaps (their nodes, the nodes' poses along the registered chain,
the nodes' scans), the match pose, the translation window and the verifier's configuration (fixed per verifier).
The verifier's own verdict cache is keyed by the node count of the tour (and a 5 cm pose bucket), so a pair
verified again after the tour grew by a node is computed afresh even when nothing it reads has changed: under the
place submap tests (``place_recognition.submap_fitness``) the same region match is often repeated, with
byte-identical inputs, in a later proposal round (counted in the issue-18 notes, Session 23 verif23). This memo
reuses those verdicts, and a second one the ambiguity landscape's two peaks (a pure function of the two submaps,
the pose and the window), which the spatial ambiguity test (``closures.spatial_ambiguity_nodes``) asks for again
round after round as the verdicts are.

It changes no result: an entry is reused only when a strong hash (BLAKE2b, 256 bits) of all the inputs' bytes
equals the stored one, so the verdict returned is the one the computation would give again.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from mapping.filter.lru import Lru

T = TypeVar("T")
_DIGEST = 32  # bytes: BLAKE2b-256


def submap_digest(centre: int, nodes: Sequence[int], rel: NDArray[np.float64],
                  scans: Sequence[NDArray[np.float64]]) -> bytes:
    """A digest of everything a local submap is built from: its centre node, its nodes, their poses ``rel`` (n, 3)
    in the centre's frame and their scans (each (m, 2), in its node's frame), shapes included."""
    h = hashlib.blake2b(digest_size=_DIGEST)
    h.update(np.asarray([centre, len(nodes)], dtype=np.int64).tobytes())
    h.update(np.asarray(nodes, dtype=np.int64).tobytes())
    h.update(np.ascontiguousarray(rel, dtype=np.float64).tobytes())
    for pts in scans:
        a = np.ascontiguousarray(pts, dtype=np.float64)
        h.update(np.asarray(a.shape, dtype=np.int64).tobytes())
        h.update(a.tobytes())
    return h.digest()


def call_digest(kind: str, ref: bytes, cur: bytes, pose: NDArray[np.float64], window_xy: float) -> bytes:
    """A digest of one verifier call: its ``kind`` (``"verdict"``, ``"landscape"``), the two submaps' digests
    (:func:`submap_digest`), the match pose's bytes (x, y, θ as float64) and the window's."""
    h = hashlib.blake2b(kind.encode(), digest_size=_DIGEST)
    h.update(ref)
    h.update(cur)
    h.update(np.ascontiguousarray(pose, dtype=np.float64).reshape(3).tobytes())
    h.update(np.float64(window_xy).tobytes())
    return h.digest()


class VerificationMemo:
    """Results by the digest of their inputs (:func:`call_digest`), at most ``size`` of them (the least recently
    stored forgotten first); ``hits`` and ``misses`` count the lookups."""

    def __init__(self, size: int = 4096) -> None:
        self._results = Lru(size)
        self.hits = 0
        self.misses = 0

    def get_or_compute(self, key: bytes, compute: Callable[[], T]) -> T:
        """The result stored under ``key``, or ``compute()``'s, stored."""
        got = self._results.get(key)
        if got is not None:
            self.hits += 1
            return got  # type: ignore[no-any-return]
        self.misses += 1
        value = compute()
        self._results.put(key, value)
        return value
