"""The consecutive match against a local submap of the last nodes' scans (nodes.register_submap_nodes): the
submap's geometry, the memory bound, and a corridor where matching the previous scan alone cannot see the travel
and the submap can."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import NodeConfig, SemmapConfig
from mapping.events import ScanEvent
from mapping.filter.chain_submap import node_submap, poses_in_last_frame, submap_points, voxel_thin
from mapping.filter.node_store import NodeStore
from mapping.filter.nodes import Node
from mapping.geometry import between, compose, transform_points, wrap_angle

_SCAN = ScanEvent(t=0.0, angle_min=0.0, angle_increment=0.01, range_min=0.0, range_max=10.0, ranges=[1.0])


def test_poses_in_last_frame_invert_the_chain():
    edges = [np.array([1.0, 0.1, 0.3]), np.array([0.8, -0.2, -0.5]), np.array([1.2, 0.0, 0.1])]
    poses = poses_in_last_frame(edges)
    assert poses.shape == (4, 3)
    np.testing.assert_allclose(poses[-1], 0.0)
    for i, e in enumerate(edges):  # each edge is the relative pose of its two nodes in the last frame
        got = between(poses[i], poses[i + 1])
        np.testing.assert_allclose([got[0], got[1], wrap_angle(got[2] - e[2])], [e[0], e[1], 0.0], atol=1e-12)


def test_the_submap_puts_every_scan_on_the_same_walls(room, rng):
    truths = [np.array([2.0, 2.0, 0.1]), np.array([3.0, 2.2, 0.4]), np.array([4.0, 2.0, -0.3])]
    scans = [room.cast(t, rng=rng) for t in truths]
    edges = [between(truths[i], truths[i + 1]) for i in range(2)]
    sub = submap_points(scans, edges)
    world = transform_points(truths[-1], sub)
    # Every submap point lies on one of the room's walls (within the scans' 1 cm noise).
    seg = room.segments
    p, e = seg[:, :2], seg[:, 2:] - seg[:, :2]
    u = np.clip(((world[:, None, :] - p) * e).sum(-1) / (e**2).sum(-1), 0.0, 1.0)
    dist = np.linalg.norm(world[:, None, :] - (p + u[..., None] * e), axis=-1).min(axis=1)
    assert dist.max() < 0.05
    # Voxel-thinned: no two points share a 5 cm cell, and fewer points than the three scans hold.
    cells = np.floor(sub / 0.05).astype(int)
    assert len(np.unique(cells, axis=0)) == len(sub) < sum(len(s) for s in scans)
    with pytest.raises(ValueError, match="edges"):
        submap_points(scans, edges[:1])


def test_voxel_thin_keeps_the_first_point_of_each_cell_in_order():
    pts = np.array([[0.01, 0.01], [0.02, 0.03], [0.3, 0.0], [0.04, 0.01], [-0.01, 0.0]])
    np.testing.assert_allclose(voxel_thin(pts, 0.05), pts[[0, 2, 4]])
    assert voxel_thin(np.zeros((0, 2))).shape == (0, 2)


def test_node_submap_takes_the_last_count_nodes():
    scans = [np.array([[float(k), 0.0]]) for k in range(5)]
    edges = [np.zeros(3)] + [np.array([1.0, 0.0, 0.0])] * 4  # node j one metre ahead of node j-1
    sub = node_submap(scans, edges, 3, 2)  # nodes 2 and 3 in node 3's frame
    np.testing.assert_allclose(sorted(sub[:, 0]), [1.0, 3.0])  # node 2's point (2, 0) is at x = 2 - 1
    assert len(node_submap(scans, edges, 1, 10)) == 2  # fewer at the start


_F = 30.0  # x of the corridor's one feature


@pytest.fixture
def corridor_with_a_pillar(corridor):
    """The 2 m wide, 60 m corridor with one pillar against its y = 0 wall at x = 30-30.4: the only thing that fixes
    the travel along it (a 10 m laser does not reach the ends)."""
    x0, x1 = _F, _F + 0.4
    pillar = [(x0, 0.0, x1, 0.0), (x1, 0.0, x1, 0.4), (x1, 0.4, x0, 0.4), (x0, 0.4, x0, 0.0)]
    return type(corridor)(np.vstack([corridor.segments, np.array(pillar, dtype=float)]))


def _drive(layout, rng: np.random.Generator, nodes: NodeConfig) -> tuple[NodeStore, list[np.ndarray]]:
    """Four nodes along the corridor. Nodes 0, 1 and 3 look along it and see the pillar; node 2 has turned to face
    the far wall (a 180° laser sees only that wall: its scan cannot fix the travel). Node 3's wheels slip: its
    odometry reports 0.3 m more travel than it made; the other edges' odometry is right."""
    truths = [np.array([_F - 4.0, 1.0, 0.0]), np.array([_F - 3.0, 1.0, 0.0]),
              np.array([_F - 2.0, 1.0, np.pi / 2]), np.array([_F - 1.0, 1.05, 0.05])]  # fmt: skip
    store = NodeStore(SemmapConfig(nodes=nodes))
    odom = truths[0]
    for k, truth in enumerate(truths):
        if k > 0:
            step = between(truths[k - 1], truth)
            odom = compose(odom, step + (np.array([0.3, 0.0, 0.0]) if k == 3 else 0.0))
        store.add_node(Node(id=k, t=float(k), odom=odom, points=layout.cast(truth, rng=rng), scan=_SCAN))
    return store, truths


def test_the_submap_fixes_the_travel_the_previous_scan_alone_cannot(corridor_with_a_pillar, rng):
    alone, truths = _drive(corridor_with_a_pillar, rng, NodeConfig())
    truth = between(truths[2], truths[3])
    edge, _ = alone.odometry_edge(3)
    # Node 2's scan holds one wall: the match is degenerate and the edge keeps the odometry's 0.3 m slip.
    assert alone.edge_source(3) == "odometry"
    assert np.hypot(*(edge[:2] - truth[:2])) > 0.25
    submap, _ = _drive(corridor_with_a_pillar, rng, NodeConfig(register_submap_nodes=3))
    edge, sig = submap.odometry_edge(3)
    # Nodes 0-2 merged hold the pillar and both walls: the match converges on the truth.
    assert submap.edge_source(3) == "match"
    assert np.hypot(*(edge[:2] - truth[:2])) < 0.03
    assert abs(wrap_angle(edge[2] - truth[2])) < np.deg2rad(0.5)
    assert (sig < 0.05).all()
    assert submap.held_references == (2,)  # still one prepared reference held
