"""Appearance proposals verified against local submaps (``place_recognition.submap_fitness``; issue 18 items 1-2).

Scan Context (:mod:`mapping.filter.place_recognition`) ranks places; on a log whose halls all look alike (FR
clinic: the right revisit's descriptor distance 0.43-0.66, the nearest look-alike's 0.54-0.72) it cannot tell a
revisit from a look-alike by a threshold, so a threshold loose enough to propose the true revisits proposes
look-alikes at most nodes. Their region match starts from the descriptor's alignment and a 4 m window, where a
look-alike converges as readily as the true place. With this option an appearance proposal (source ``place``,
``place+spatial``, ``place+grown``) that converged must also pass the submap tests of
:mod:`mapping.filter.closure_submaps` (score, a chain of agreeing scans, the ambiguity test, free-space conflict) at
``place_recognition.submap_fitness`` before it becomes a constraint; proposals of the spatial prior are left as
they are (``closures.submap_fitness`` verifies every proposal instead, and takes precedence). With
``place_recognition.submap_tests = "chain_ambiguity"`` only the chain and the ambiguity test refuse: on FR clinic
the right closures of the return to the start score 0.26-0.36 on their submaps (±10 nodes of sparse long-range
scans seen from the other way) and meet 6-11 % free space, so the score and free-space tests refuse them with the
look-alikes, while every look-alike there either has no chain of agreeing scans or a second peak as high.

Deviation from the ICRA 2014 paper (docs/semantic-graph.md, "Place recognition"): the paper accepts any converged
match and has no appearance proposals at all.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from mapping.config import SemmapConfig
from mapping.filter.closure_submaps import SubmapVerdict, SubmapVerifier
from mapping.filter.node_store import NodeStore
from mapping.trace import ProposalSource

#: One converged match of a round: candidate region, reference node, current node, match pose (x, y, θ).
Converged = tuple[int, int, int, NDArray[np.float64]]


def is_appearance(source: ProposalSource | None) -> bool:
    """Whether a proposal came from place recognition (alone or beside the spatial prior)."""
    return source is not None and source.startswith("place")


def place_verifier(config: SemmapConfig, store: NodeStore) -> SubmapVerifier:
    """The submap verifier of appearance proposals: :class:`SubmapVerifier` with ``closures.submap_fitness`` set to
    ``place_recognition.submap_fitness`` (every other submap parameter is the closures section's), measuring the
    contradicting runs only where a test reads them (``all_fields=False``: in the "share" conflict mode none does)."""
    fitness = config.place_recognition.submap_fitness
    if fitness is None:
        raise ValueError("place_recognition.submap_fitness is not set")
    closures = config.closures.model_copy(update={"submap_fitness": fitness})
    return SubmapVerifier(config.model_copy(update={"closures": closures}), store, all_fields=False)


def refused_places(verifier: SubmapVerifier, converged: Sequence[Converged], sources: dict[int, ProposalSource],
                   windows: dict[int, tuple[float, float]]) -> set[int]:
    """Indices of the ``converged`` matches that came from appearance and fail the submap tests; ``sources`` and
    ``windows`` are the round's, by candidate region."""
    out: set[int] = set()
    for k, (region, ref_node, cur_node, pose) in enumerate(converged):
        if is_appearance(sources.get(region)):
            if not passes(verifier.verify(ref_node, cur_node, pose, windows[region][0]), verifier.config):
                out.add(k)
    return out


def passes(verdict: SubmapVerdict, config: SemmapConfig) -> bool:
    """Whether an appearance proposal's submap verdict lets it through: every test (``place_recognition.submap_tests
    = "all"``), or only the chain of agreeing scans (at least ``closures.chain_nodes``) and the ambiguity test (the
    second peak below ``closures.ambiguity_ratio`` of the first) with ``"chain_ambiguity"``; with
    ``place_recognition.turned_alternative_ratio`` set, in either mode the match turned by 180° must also score below
    that share of the match's peak (``SubmapVerdict.turned``)."""
    ratio = config.place_recognition.turned_alternative_ratio
    if ratio is not None and verdict.turned >= ratio * verdict.peak:
        return False  # the match turned by 180° fits as well: ambiguous (SubmapVerifier.turned_score)
    if config.place_recognition.submap_tests == "all":
        return verdict.accepted
    c = config.closures
    return verdict.chain >= c.chain_nodes and verdict.peak > 0.0 and verdict.second < c.ambiguity_ratio * verdict.peak
