"""The heading bound of appearance proposals (``place_recognition.heading_sigma0_deg``, issue 18): a place match
whose heading disagrees with the particle's own estimate beyond a bound that grows with the path and turn since the
particle's last closure (the chain its closures leave between the two nodes) is refused; so a chain that drifted far
in heading (Intel: right closures 47-59° off it) does not widen the bound where the particle keeps closing loops."""

from __future__ import annotations

import math

import numpy as np
import pytest
from loop_worlds import turned_joins, turned_twin_path, turned_twin_rooms
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.place_heading import ChainTravel, PlaceHeadingBound
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import ClosureRefused, EventLog

BOUND = {"place_recognition.heading_sigma0_deg": 2.0, "place_recognition.heading_drift_deg_per_sqrt_m": 1.0,
         "place_recognition.heading_bound_sigmas": 3.0}  # fmt: skip


def test_the_bound_grows_with_the_chain_the_particles_closures_leave_between_the_two_nodes() -> None:
    """A 100 m walk of 1 m steps turning 1° each: the chain's heading has drifted by 100° between nodes 0 and 100.
    Matched at the truth, node 100 against node 0 disagrees with the chain by 100°: beyond a bound grown over 100 m
    with no closure (3 · (2 + 1 · √100) = 36°), within the bound when a closure joined node 96 to node 0 and pulled the
    particle's headings back (3 · (2 + √4) = 12°, 5° off); a turn by 180° is refused either way."""
    travel = ChainTravel()
    travel.catch_up(101, lambda k: np.array([1.0, 0.0, math.radians(1.0)]))
    bound = PlaceHeadingBound(sigma0_deg=2.0, drift_deg_per_sqrt_m=1.0, drift_deg_per_sqrt_deg=0.0, sigmas=3.0)
    chain = np.array([[k, 0.0, math.radians(k)] for k in range(101)])
    drifted = bound.verdict(chain, [], travel, 0, 100, 0.0)
    assert drifted.path_m == pytest.approx(100.0) and drifted.turn_deg == pytest.approx(100.0)
    assert drifted.bound_deg == pytest.approx(36.0) and drifted.gap_deg == pytest.approx(100.0) and drifted.refused
    corrected = chain.copy()
    corrected[:, 2] = np.radians(np.linspace(0.0, 5.0, 101))
    right = bound.verdict(corrected, [(0, 96), (40, 50)], travel, 0, 100, 0.0)
    assert right.path_m == pytest.approx(4.0) and right.bound_deg == pytest.approx(12.0)
    assert right.gap_deg == pytest.approx(5.0) and not right.refused
    assert bound.verdict(corrected, [(0, 96)], travel, 0, 100, math.pi).refused
    # a closure away from the two nodes' stretch shortens nothing; one inside it shortens it by its span
    assert bound.verdict(chain, [(40, 50)], travel, 60, 100, 0.0).path_m == pytest.approx(40.0)
    assert bound.verdict(chain, [(50, 40)], travel, 0, 100, 0.0).path_m == pytest.approx(90.0)
    turned = PlaceHeadingBound(2.0, 0.0, 1.0, 3.0).verdict(corrected, [(96, 0)], travel, 0, 100, 0.0)
    assert turned.turn_deg == pytest.approx(4.0) and turned.bound_deg == pytest.approx(12.0)


@pytest.fixture(scope="module")
def turned_tour():
    return drive(turned_twin_rooms(), turned_twin_path())



@pytest.mark.parametrize("chain_admits", [False, True])
def test_the_turned_twin_room_proposed_by_appearance_is_refused(turned_tour, chain_admits: bool) -> None:
    """Room B is room A turned by 90°: place recognition proposes A for B and, unverified, the mapper joins them
    turned. With the bound (no closure before B: it grows over the whole corridor, 3 · (2 + √d) < 90° for d < 800 m)
    every particle refuses the turned match, reports it, and none holds it; the registered chain
    (``heading_chain_admits``) has not turned either, so it admits nothing back."""
    events, t, truth = turned_tour
    trap = {"place_recognition.enabled": True, "place_recognition.max_distance": 0.6}
    base = SemmapConfig(particles=ParticleConfig(count=3, seed=0)).with_overrides(trap)
    assert base.place_recognition.heading_sigma0_deg is None  # off by default
    assert not base.place_recognition.heading_chain_admits
    if not chain_admits:
        naive = SemanticGraphMapper(base).run(events)
        at = truth[np.searchsorted(t, np.array([n.t for n in naive.nodes]) - 1e-3)]
        assert all(turned_joins(naive, at)), "the trap: unverified place recognition joins A and B turned by 90°"

    log = EventLog()
    bounded = base.with_overrides({**BOUND, "place_recognition.heading_chain_admits": chain_admits})
    mapper = SemanticGraphMapper(bounded, observers=[log]).run(events)
    at = truth[np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)]
    assert not any(turned_joins(mapper, at))
    refused = [e for e in log.events if isinstance(e, ClosureRefused)]
    assert refused and all(e.test == "place_heading" and e.value > e.bound for e in refused)
    assert {e.particle for e in refused} == {0, 1, 2}
    assert all(abs(e.value - 90.0) < 15.0 for e in refused)  # the turned twin, not some other match
