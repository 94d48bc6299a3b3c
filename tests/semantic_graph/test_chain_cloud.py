"""Region clouds built from the registered odometry chain (``region_match.chain_cloud``): their shape is the chain's,
so a bent particle estimate does not bend them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from loop_worlds import ring_corridor
from two_room_world import drive

from mapping.config import ParticleConfig, RegionMatchConfig, SemmapConfig
from mapping.filter.node_store import NodeStore
from mapping.filter.region_matching import RegionMatcher, chain_relative, chain_runs
from mapping.geometry import between, compose
from mapping.semantic_graph import SemanticGraphMapper

# Up the ring corridor's left side and along its top: 30 m of path, about a node a metre, one particle.
LEG = [(1.5, 1.5), (1.5, 13.5), (19.5, 13.5)]


@pytest.fixture(scope="module")
def tour() -> tuple[NodeStore, np.ndarray]:
    events, _, _ = drive(ring_corridor(), LEG)
    mapper = SemanticGraphMapper(SemmapConfig(particles=ParticleConfig(count=1, seed=0))).run(events)
    assert len(mapper.nodes) >= 26
    return mapper.evidence.store, mapper.particles[0].est.copy()


def _bent(est: np.ndarray, pivot: int, degrees: float) -> np.ndarray:
    """``est`` with every node after ``pivot`` turned by ``degrees`` about it: what a wrong closure does to a map."""
    out = est.copy()
    turn = np.array([0.0, 0.0, math.radians(degrees)])
    for n in range(pivot + 1, len(est)):
        out[n] = compose(compose(est[pivot], turn), between(est[pivot], est[n]))
    return out


def test_chain_runs_split_where_more_than_the_gap_lies_between_nodes() -> None:
    assert chain_runs([7, 3, 4, 9, 30, 31], gap=0) == [[3, 4], [7], [9], [30, 31]]
    assert chain_runs([7, 3, 4, 9, 30, 31], gap=1) == [[3, 4], [7, 9], [30, 31]]
    assert chain_runs([7, 3, 4, 9, 30, 31], gap=2) == [[3, 4, 7, 9], [30, 31]]


def test_a_chain_cloud_is_the_composed_consecutive_edges(tour: tuple[NodeStore, np.ndarray]) -> None:
    store, est = tour
    n = len(store.nodes)
    frame = n // 2
    near = list(range(frame - 5, frame + 6))
    far = list(range(1, 6))  # a second run, as a revisit of the region would be
    use = [frame, *[k for k in near if k != frame], *far]
    rel = chain_relative(store, frame, use, est, gap=2)
    at = {k: rel[i] for i, k in enumerate(use)}
    np.testing.assert_array_equal(at[frame], np.zeros(3))
    # Round trip: each consecutive pair of a run is that pair's registered edge.
    for run in (near, far):
        for a, b in zip(run, run[1:]):
            np.testing.assert_allclose(between(at[a], at[b]), store.odometry_edge(b)[0], atol=1e-9)
    # The other run is placed by the particle at its middle node, and only there.
    np.testing.assert_allclose(at[far[2]], between(est[frame], est[far[2]]), atol=1e-9)
    np.testing.assert_allclose(at[frame + 5], compose(at[frame + 4], store.odometry_edge(frame + 5)[0]), atol=1e-12)


@pytest.mark.parametrize("chain", [True, False])
def test_a_bent_estimate_bends_the_cloud_only_without_the_chain(tour: tuple[NodeStore, np.ndarray], chain: bool) -> None:
    store, est = tour
    frame = len(store.nodes) // 2
    region = list(range(frame - 6, frame + 7))
    other = list(range(1, 7))
    bent = _bent(est, frame + 2, 8.0)  # a bend inside the region, 2 nodes past its frame node
    cfg = SemmapConfig(region_match=RegionMatchConfig(chain_cloud=chain, workers=1))
    straight = RegionMatcher(cfg, store).match_regions(region, other, est, cur_anchor=frame, ref_anchor=3)
    turned = RegionMatcher(cfg, store).match_regions(region, other, bent, cur_anchor=frame, ref_anchor=3)
    assert straight.cur_node == turned.cur_node == frame
    if chain:
        np.testing.assert_array_equal(turned.cur_cloud, straight.cur_cloud)
        np.testing.assert_array_equal(turned.ref_cloud, straight.ref_cloud)
    else:  # the scans up to 4 nodes (about 4 m) past the bend moved by 8° of that
        assert len(turned.cur_cloud) != len(straight.cur_cloud) or np.abs(turned.cur_cloud - straight.cur_cloud).max() > 0.2
