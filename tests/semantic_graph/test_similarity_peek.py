"""A diagnostic read of a node similarity (``Similarity.peek``) leaves the mapper's cache as it was: the cache keeps
the first asker's poses, so an observer that filled it would decide the value the mapper reads later."""

from __future__ import annotations

import numpy as np
from test_merge_covisibility import mapped_two_rooms

from mapping.config import ParticleConfig, SemmapConfig


def test_peek_computes_an_uncached_similarity_without_caching_it() -> None:
    mapper, room_a, room_b = mapped_two_rooms(SemmapConfig(particles=ParticleConfig(count=1, seed=0)))
    sim, est = mapper.evidence.similarity, mapper.ml_particle().est
    i, j = next((i, j) for i in room_a for j in room_b if not sim.cached(i, j))
    moved = est.copy()
    moved[j, :2] = est[i, :2]  # another particle's belief: node j on top of node i
    seen = sim.peek(i, j, moved)
    assert not sim.cached(i, j)
    value = sim.overlap(i, j, est)  # the mapper's own read, at its own poses
    assert sim.cached(i, j) and value != seen, (value, seen)
    assert sim.peek(i, j, moved) == value  # once cached, a peek reads the cache like the mapper
    assert np.isfinite(value)
