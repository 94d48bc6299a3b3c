"""The heading test of loop closures (closures.heading_sigma0_deg): a closure turned against the registered odometry
chain is refused, one that agrees with it is kept, with a bound that grows with the chain's path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from loop_worlds import turned_joins, turned_twin_path, turned_twin_rooms
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.closure_verification import OdometryChain
from mapping.filter.heading_check import HeadingCheck, heading_bound_deg, heading_difference_deg
from mapping.geometry import between, compose
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import ClosureRefused, EventLog

HEADING = {"closures.heading_sigma0_deg": 1.0, "closures.heading_drift_deg_per_sqrt_m": 0.25,
           "closures.heading_bound_sigmas": 3.0}  # fmt: skip


def test_the_bound_grows_with_the_square_root_of_the_path() -> None:
    kw = {"sigma0_deg": 1.0, "drift_deg_per_sqrt_m": 0.5, "sigmas": 3.0}
    assert heading_bound_deg(0.0, **kw) == pytest.approx(3.0)
    assert heading_bound_deg(100.0, **kw) == pytest.approx(3.0 * (1.0 + 0.5 * 10.0))
    assert heading_bound_deg(400.0, **kw) - heading_bound_deg(0.0, **kw) == pytest.approx(
        2.0 * (heading_bound_deg(100.0, **kw) - heading_bound_deg(0.0, **kw)))  # fmt: skip
    with pytest.raises(ValueError, match="path_m: must be >= 0"):
        heading_bound_deg(-1.0, **kw)


def test_the_heading_difference_is_wrapped() -> None:
    turned = heading_difference_deg([0.0, 0.0, math.radians(179.0)], [5.0, 1.0, math.radians(-179.0)])
    assert turned == pytest.approx(2.0)
    assert heading_difference_deg([0.0, 0.0, math.radians(90.0)], [0.0, 0.0, 0.0]) == pytest.approx(90.0)


def test_a_closure_turned_by_90_degrees_is_refused_and_the_consistent_one_kept() -> None:
    """A 40 m square walk: the true revisit of its start (chain heading drifted by 2°) passes, the same place
    matched turned by 90° (a corridor onto the neighbouring one) does not, at the same path length."""
    chain = OdometryChain()
    for side in range(4):
        for k in range(10):
            chain.append([1.0, 0.0, math.pi / 2 + (math.radians(2.0) if side == 3 else 0.0) if k == 9 else 0.0])
    check = HeadingCheck(sigma0_deg=1.0, drift_deg_per_sqrt_m=0.25, sigmas=3.0)
    truth = np.array([0.0, 0.0, 0.0])  # node 40 is back at node 0, facing the same way
    turned = compose(truth, np.array([0.0, 0.0, math.pi / 2]))
    ok = check.verdict(chain, 0, 40, truth)
    bad = check.verdict(chain, 0, 40, turned)
    assert ok.path_m == pytest.approx(40.0) and ok.bound_deg == pytest.approx(3.0 * (1.0 + 0.25 * math.sqrt(40.0)))
    assert ok.disagreement_deg == pytest.approx(2.0, abs=1e-6) and not ok.refused
    assert bad.disagreement_deg == pytest.approx(88.0, abs=1e-6) and bad.refused
    assert check.verdict(chain, 40, 0, between(turned, np.zeros(3))).refused  # either order


@pytest.fixture(scope="module")
def turned_tour():
    return drive(turned_twin_rooms(), turned_twin_path())



def test_the_turned_twin_room_is_refused_before_it_becomes_a_constraint(turned_tour) -> None:
    """Room B is room A turned by 90°: place recognition (rotation invariant) proposes A for B, the match converges
    with the rooms' headings equal while the chain has turned by 90°, and without the heading test the mapper
    joins them. With it the turned look-alike is refused, reported, and no particle holds it."""
    events, t, truth = turned_tour
    # The corridor outside B runs along its door, not across it as outside A: the submap descriptors differ beyond
    # the rooms, so the trap needs a looser descriptor bound than the default 0.35.
    trap = {"place_recognition.enabled": True, "place_recognition.max_distance": 0.6}
    base = SemmapConfig(particles=ParticleConfig(count=3, seed=0)).with_overrides(trap)
    assert base.closures.heading_sigma0_deg is None  # off by default
    naive = SemanticGraphMapper(base).run(events)
    at = truth[np.searchsorted(t, np.array([n.t for n in naive.nodes]) - 1e-3)]
    assert all(turned_joins(naive, at)), "the trap: unverified place recognition joins A and B turned by 90°"

    log = EventLog()
    mapper = SemanticGraphMapper(base.with_overrides(HEADING), observers=[log]).run(events)
    assert not any(turned_joins(mapper, at))
    refused = [e for e in log.events if isinstance(e, ClosureRefused)]
    assert refused and all(e.test == "heading" and e.value > e.bound for e in refused)
    assert {e.particle for e in refused} == {0, 1, 2}
    assert all(abs(e.value - 90.0) < 15.0 for e in refused)  # the turned twin, not some other match
