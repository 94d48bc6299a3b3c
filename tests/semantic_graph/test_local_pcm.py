"""PCM over short chain stretches (closures.pcm_pair_nodes, mapping/filter/local_pcm.py): after a stretch where the
chain's heading slipped, the right closures of a revisit survive (PCM's own check of each against the chain refuses
them) and the look-alike among them is still refuted by its neighbours."""

from __future__ import annotations

import math

import numpy as np

from mapping.config import RegionMatchConfig
from mapping.filter.closure_verification import Closure, ClosureVerifier, OdometryChain
from mapping.filter.local_pcm import LocalClosureVerifier
from mapping.geometry import between, compose


def test_short_stretch_pcm_keeps_the_revisit_after_a_slip_and_refutes_the_look_alike() -> None:
    # A 10 m square driven twice in 0.5 m steps; the chain has the truth's steps but a 30° heading slip at step 40.
    steps = [np.array([0.5, 0.0, math.pi / 2 if k % 20 == 19 else 0.0]) for k in range(160)]
    truth, chain = [np.zeros(3)], OdometryChain(sigma_scale=1.0)
    for k, s in enumerate(steps):
        truth.append(compose(truth[-1], s))
        chain.append(s + np.array([0.0, 0.0, math.radians(30.0) if k == 40 else 0.0]))
    m = RegionMatchConfig()
    floor = np.diag([m.sigma_xy**2, m.sigma_xy**2, m.sigma_theta**2])
    closures = [Closure(a, a + 80, between(truth[a], truth[a + 80]), floor) for a in (2, 5, 8, 11)]
    # Node 92 matched onto node 6 as if it stood 3 m further on: another stretch of the same corridor.
    closures.append(Closure(6, 92, compose(between(truth[6], truth[92]), np.array([3.0, 0.0, 0.0])), floor))
    assert ClosureVerifier(16.3, chain).refuted(closures) == [0, 1, 2, 3, 4]  # PCM as is loses the revisit
    assert LocalClosureVerifier(16.3, chain, span=20).refuted(closures) == [4]


def test_a_look_alike_against_one_right_closure_takes_both_out_until_a_second_one_agrees() -> None:
    # A precise chain round a 10 m square, twice; the look-alike (node 92 onto 6, 3 m off) arrives first.
    steps = [np.array([0.5, 0.0, math.pi / 2 if k % 20 == 19 else 0.0]) for k in range(160)]
    truth, chain = [np.zeros(3)], OdometryChain(sigma_scale=1.0)
    for s in steps:
        truth.append(compose(truth[-1], s))
        chain.append(s)
    m = RegionMatchConfig()
    floor = np.diag([m.sigma_xy**2, m.sigma_xy**2, m.sigma_theta**2])
    look_alike = Closure(6, 92, compose(between(truth[6], truth[92]), np.array([3.0, 0.0, 0.0])), floor)
    right = [Closure(a, a + 80, between(truth[a], truth[a + 80]), floor) for a in (8, 11)]
    verifier = LocalClosureVerifier(16.3, chain, span=20)
    assert verifier.refuted([look_alike, right[0]]) == [0, 1]  # a tie: neither bends the map
    assert verifier.refuted([look_alike, *right]) == [0]  # a second closure of the revisit decides
