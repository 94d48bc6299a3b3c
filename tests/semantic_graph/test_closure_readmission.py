"""Closures refused early come back (closures.readmit_revisit_nodes, mapping/filter/closure_readmission.py): on a
square driven twice with a precise chain, a look-alike of the revisit that arrives first wins every one-against-one
vote of PCM decided at arrival; chosen per revisit over every closure seen so far, it leaves once two right ones
agree, and the right ones refused before it lost come back."""

from __future__ import annotations

import math

import numpy as np

from mapping.config import RegionMatchConfig
from mapping.filter.closure_readmission import maximum_cliques, readmitted, revisit_choice, revisit_groups
from mapping.filter.closure_verification import Closure, ClosureVerifier, OdometryChain
from mapping.geometry import between, compose


def square_twice() -> tuple[list[np.ndarray], OdometryChain]:
    steps = [np.array([0.5, 0.0, math.pi / 2 if k % 20 == 19 else 0.0]) for k in range(160)]
    truth, chain = [np.zeros(3)], OdometryChain(sigma_scale=1.0)
    for s in steps:
        truth.append(compose(truth[-1], s))
        chain.append(s)
    return truth, chain


def test_a_look_alike_accepted_first_leaves_and_the_refused_right_closures_return() -> None:
    truth, chain = square_twice()
    m = RegionMatchConfig()
    floor = np.diag([m.sigma_xy**2, m.sigma_xy**2, m.sigma_theta**2])
    # Node 92 matched onto node 6 as if it stood 3 m further on (another stretch of the same corridor), first;
    # then three right closures of the same revisit, one per round, and one of another revisit (node 150 onto 70).
    look_alike = Closure(6, 92, compose(between(truth[6], truth[92]), np.array([3.0, 0.0, 0.0])), floor)
    arrivals = [look_alike] + [Closure(a, a + 80, between(truth[a], truth[a + 80]), floor) for a in (8, 11, 14, 70)]
    verifier = ClosureVerifier(16.3, chain)
    # PCM decided at arrival: the refused closure is gone, so the look-alike wins each one-against-one vote.
    kept: list[Closure] = []
    for c in arrivals:
        bad = set(verifier.refuted([*kept, c]))
        kept = [k for i, k in enumerate([*kept, c]) if i not in bad]
    assert look_alike in kept and len(kept) == 2  # the look-alike and the other revisit's closure
    # Per revisit over every closure seen so far: after the second right closure the look-alike leaves.
    assert readmitted(verifier, arrivals[:2], span=20) == []  # one against one: a tie is nobody's
    assert readmitted(verifier, arrivals[:3], span=20) == [1, 2]
    assert readmitted(verifier, arrivals, span=20) == [1, 2, 3, 4]
    assert revisit_groups(arrivals, span=20) == [[0, 1, 2, 3], [4]]


def test_the_maximum_cliques_are_exact_and_all_found() -> None:
    # Two triangles sharing vertex 2, and a vertex 5 joined to 0 only: a greedy grow from 5 finds a pair.
    edges = [(0, 1), (0, 2), (1, 2), (2, 3), (2, 4), (3, 4), (0, 5)]
    adj = np.eye(6, dtype=bool)
    for a, b in edges:
        adj[a, b] = adj[b, a] = True
    assert maximum_cliques(adj) == [[0, 1, 2], [2, 3, 4]]


def test_a_revisit_after_a_long_loop_waits_for_its_quorum_and_a_short_loop_does_not() -> None:
    truth, chain = square_twice()
    m = RegionMatchConfig()
    floor = np.diag([m.sigma_xy**2, m.sigma_xy**2, m.sigma_theta**2])
    long_loop = [Closure(a, a + 80, between(truth[a], truth[a + 80]), floor) for a in (8, 11, 14)]
    short_loop = Closure(100, 112, between(truth[100], truth[112]), floor)
    verifier = ClosureVerifier(16.3, chain)
    assert revisit_choice(verifier, [*long_loop[:2], short_loop], span=20, quorum=3) == ([2], [0, 1])
    assert revisit_choice(verifier, [*long_loop, short_loop], span=20, quorum=3) == ([0, 1, 2, 3], [])
