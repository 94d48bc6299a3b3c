"""The semantic-graph filter (ICRA 2014 Algorithm 1) on small exact worlds."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from two_room_world import drive, two_rooms

from mapping.config import (
    ClosureConfig, EdgeProposalConfig, ParticleConfig, RegionConfig, SemmapConfig,
)
from mapping.filter.closures import own_poses
from mapping.filter.weights import normalise_log_weights
from mapping.map_export import semantic_map, trajectory
from mapping.semantic_graph import SemanticGraphMapper

DIGEST = "sha256:" + "0" * 64
# Room A (x < 6.5) then through the door into room B, staying there a while.
TWO_ROOM_PATH = [(1.5, 1.5), (4, 3), (5.5, 3), (8, 3), (11.5, 2.5), (11.5, 4.5), (8.5, 4.5)]
# A -> B -> back into A: the revisit of A.
REVISIT_PATH = [(1.5, 1.5), (4, 3), (5.5, 3), (8, 3), (11.5, 2.5), (11.5, 4.5), (8.5, 4.5), (8, 3), (4, 3), (1.5, 2.0), (1.5, 4.5), (4.5, 4.5)]


def _room_of(t_nodes: list[float], t: np.ndarray, truth: np.ndarray) -> np.ndarray:
    idx = np.searchsorted(t, np.asarray(t_nodes) - 1e-3)
    return np.where(truth[idx, 0] < 6.5, "A", "B")


def _majority(p, nodes: np.ndarray) -> int:
    return Counter(p.topology.region_of[i] for i in nodes).most_common(1)[0][0]


@pytest.fixture(scope="module")
def two_room_run():
    occ, _ = two_rooms()
    events, t, truth = drive(occ, TWO_ROOM_PATH)
    cfg = SemmapConfig(particles=ParticleConfig(count=10, seed=0), regions=RegionConfig(alpha=20.0))
    mapper = SemanticGraphMapper(cfg).run(events)
    return mapper, _room_of([n.t for n in mapper.nodes], t, truth)


def test_two_room_tour_splits_at_the_door(two_room_run) -> None:
    mapper, rooms = two_room_run
    a, b = np.flatnonzero(rooms == "A"), np.flatnonzero(rooms == "B")
    separated = [p for p in mapper.particles if _majority(p, a) != _majority(p, b)]
    assert len(separated) >= 8  # measured 9/10 at alpha = 20
    ml = mapper.ml_particle()
    ra, rb = _majority(ml, a), _majority(ml, b)
    assert ra != rb
    # The regions are the rooms: each room's majority region holds (almost) only that room's nodes.
    for region, own in ((ra, a), (rb, b)):
        members = set(ml.topology.members[region])
        assert len(members & set(own.tolist())) / len(members) >= 0.8


def test_weights_stay_normalised_through_resampling() -> None:
    occ, _ = two_rooms()
    events, _, _ = drive(occ, TWO_ROOM_PATH)
    # ESS fraction 1.0 resamples whenever the weights are not exactly uniform.
    cfg = SemmapConfig(particles=ParticleConfig(count=6, seed=3, resample_ess_fraction=1.0))
    mapper = SemanticGraphMapper(cfg)
    for ev in events:
        if mapper.push(ev):
            w = mapper.weights()
            assert w.shape == (6,) and abs(w.sum() - 1.0) < 1e-9 and (w >= 0).all()
    assert mapper.resamples > 0
    assert sorted(p.id for p in mapper.particles) == list(range(6))


@pytest.fixture(scope="module")
def revisit_run():
    occ, _ = two_rooms()
    events, t, truth = drive(occ, REVISIT_PATH, seed=1)
    cfg = SemmapConfig(particles=ParticleConfig(count=10, seed=0), regions=RegionConfig(alpha=20.0))
    mapper = SemanticGraphMapper(cfg).run(events)
    return mapper, events, _room_of([n.t for n in mapper.nodes], t, truth)


def test_revisit_closes_a_loop_with_a_converged_scan_match(revisit_run) -> None:
    mapper, _, _ = revisit_run
    closed = [p for p in mapper.particles if p.edges_accepted > 0]
    assert closed, "no particle accepted a region edge"
    p = closed[0]
    constraints = [f for f in p.poses.factors if f.kind == "constraint"]
    assert constraints, "an accepted edge must add a pose-graph constraint"


def test_revisit_merges_back_into_the_old_region(revisit_run) -> None:
    mapper, _, rooms = revisit_run
    a = np.flatnonzero(rooms == "A")
    first = a[a < len(rooms) // 2]
    again = a[a >= len(rooms) // 2]
    merged = [p for p in mapper.particles if p.merges > 0 and _majority(p, first) == _majority(p, again)]
    assert merged, "no particle merged the revisit of room A into its first visit"


def test_same_seed_gives_the_identical_map(revisit_run) -> None:
    mapper, events, _ = revisit_run
    again = SemanticGraphMapper(mapper.config).run(events)
    assert semantic_map(again, input_digest=DIGEST).to_json() == semantic_map(mapper, input_digest=DIGEST).to_json()


def test_trajectory_has_a_pose_per_scan_and_nodes_agree(revisit_run) -> None:
    mapper, events, _ = revisit_run
    traj = trajectory(mapper)
    n_scans = sum(1 for e in events if e.type == "scan")
    assert len(traj) == n_scans
    ml = mapper.ml_particle()
    for node in mapper.nodes:
        k = int(np.searchsorted(traj.t, node.t))
        assert np.allclose(traj.poses[k], ml.est[node.id])


def test_particle_copy_is_independent_of_its_parent(revisit_run) -> None:
    mapper, _, _ = revisit_run
    parent = mapper.particles[0]
    before_regions = {r: list(m) for r, m in parent.topology.members.items()}
    before_pose = parent.poses.estimate(len(mapper.nodes) - 1)
    child = parent.copy(new_id=99)
    k = len(mapper.nodes)
    child.topology.add_node(k)
    child.poses.add_node(k, child.est[-1] + np.array([1.0, 0.0, 0.0]), odometry_from=k - 1)
    child.poses.add_constraint(0, k - 1, np.array([5.0, 5.0, 1.0]), sigmas=np.array([0.01, 0.01, 0.01]))
    child.poses.update()
    assert {r: list(m) for r, m in parent.topology.members.items()} == before_regions
    assert k not in parent.poses
    assert np.allclose(parent.poses.estimate(k - 1), before_pose)
    assert not np.allclose(child.poses.estimate(k - 1), before_pose)


def test_baseline_makes_fixed_sequential_regions_and_never_merges() -> None:
    occ, _ = two_rooms()
    events, _, _ = drive(occ, REVISIT_PATH, seed=1)
    cfg = SemmapConfig(particles=ParticleConfig(count=3), regions=RegionConfig(baseline="fixed", baseline_nodes=4))
    mapper = SemanticGraphMapper(cfg).run(events)
    for p in mapper.particles:
        assert p.merges == 0
        sizes = [len(p.topology.members[r]) for r in p.topology.regions()]
        assert all(s == 4 for s in sizes[:-1]) and 1 <= sizes[-1] <= 4
        # Sequential: every region is a run of consecutive nodes.
        for r in p.topology.regions():
            m = p.topology.members[r]
            assert m == list(range(m[0], m[0] + len(m)))


def test_weights_from_log_weights() -> None:
    w = normalise_log_weights([-1000.0, -1000.0 + np.log(3.0)])
    assert np.allclose(w, [0.25, 0.75])


def test_region_edge_information_is_in_the_factor_frame_and_frees_a_degenerate_direction() -> None:
    from mapping.filter.closures import edge_information
    from mapping.filter.scan_matching import ScanMatchResult
    from mapping.filter.region_matching import RegionMatch

    region_match = SemmapConfig().region_match
    info = np.diag([1e6, 1e2, 1e5])  # ICP: x (reference frame) well fixed, y weakly
    pose = np.array([1.0, 2.0, np.pi / 2])
    res = ScanMatchResult(pose=pose, converged=True, fitness=1.0, rmse=0.01, iterations=5, information=info)
    empty = np.zeros((0, 2))
    strong = edge_information(RegionMatch(0, 1, res, empty, empty), region_match)
    # ICP covariance plus the 0.1 m floor, rotated by the relative heading (90°): the reference x is the
    # factor's -y, so y is now the stiff axis.
    assert np.allclose(np.diag(strong)[:2], [1 / (0.01 + 1e-2), 1 / (0.01 + 1e-6)], rtol=1e-6)
    weak = edge_information(RegionMatch(0, 1, res, empty, empty, weak_direction=np.array([0.0, 1.0])), region_match)
    cov = np.linalg.inv(weak)
    assert np.sqrt(cov[0, 0]) > 1.5  # the free direction gets about degenerate_sigma (2 m)
    assert np.sqrt(cov[1, 1]) < 0.2  # the constrained one keeps the floor


def test_current_region_proposals_add_edge_attempts(revisit_run) -> None:
    _, events, _ = revisit_run
    base = dict(particles=ParticleConfig(count=4, seed=0), regions=RegionConfig(alpha=20.0))
    off = SemanticGraphMapper(SemmapConfig(**base)).run(events)
    on = SemanticGraphMapper(SemmapConfig(**base, edges=EdgeProposalConfig(current_proposals_every=3))).run(events)
    assert sum(p.edges_tried for p in on.particles) > sum(p.edges_tried for p in off.particles)


def test_nearest_pair_edge_ends_are_the_two_regions_closest_nodes() -> None:
    from types import SimpleNamespace

    from mapping.filter.edges import edge_ends
    from mapping.filter.topology import Topology

    topo = Topology()
    for k in range(8):
        topo.add_node(k, topo.new_region() if k in (0, 4) else None)
    # Region 0: nodes 0-3 along y = 0; region 1: nodes 4-7 coming back along y = 0.5, ending near node 0.
    est = np.array([[x, 0.0, 0.0] for x in (0, 1, 2, 3)] + [[x, 0.5, np.pi] for x in (6, 4, 2.7, 0.2)])
    p = SimpleNamespace(topology=topo, est=est)
    mean = EdgeProposalConfig(distance="nearest_node")
    pair = EdgeProposalConfig(distance="nearest_pair")
    mi = topo.mean_node(1, est)  # node 5 or 6, the middle of region 1
    assert edge_ends(p, 1, 0, mi, pair) == (7, 0)  # 0.54 m apart
    # nearest_node keeps R_i's mean node and takes R_j's node nearest to it.
    ni, nj = edge_ends(p, 1, 0, mi, mean)
    assert ni == mi and nj == int(np.argmin(np.hypot(*(est[:4, :2] - est[mi, :2]).T)))


def test_the_closure_consistency_test_keeps_the_true_revisit_closure(revisit_run) -> None:
    _, events, _ = revisit_run
    cfg = SemmapConfig(
        particles=ParticleConfig(count=10, seed=0), regions=RegionConfig(alpha=20.0),
        closures=ClosureConfig(residual_chi2=16.3),
    )  # fmt: skip
    mapper = SemanticGraphMapper(cfg).run(events)
    kept = [p for p in mapper.particles if p.edges_accepted > 0]
    assert kept, "the consistency test removed the revisit's (correct) closure"
    for p in kept:  # every accepted edge has its constraint (removed ones left the graph), agreeing with it
        positions = [i for i, f in enumerate(p.poses.factors) if f.kind == "constraint"]
        assert len(positions) == p.edges_accepted
        assert max(p.poses.chi2(i) for i in positions) <= 16.3


def test_copy_on_write_pose_graphs_give_the_same_map_as_independent_copies(revisit_run) -> None:
    """Resampled duplicates share their parent's iSAM2 graph until one adds its own constraint; the map, every
    particle's estimates and weights are those of copying at resampling. (With batched odometry a sibling's read
    can hand the shared buffer to iSAM2 earlier than the particle itself would, which iSAM2's relinearisation
    thresholds may turn into sub-threshold differences; one update per node makes the equality exact.)"""
    mapper, events, _ = revisit_run
    assert mapper.config.particles.share_pose_graphs
    per_node = mapper.config.model_copy(
        update={"pose_graph": mapper.config.pose_graph.model_copy(update={"batch_odometry": False})}
    )
    cfg = per_node.model_copy(update={"particles": per_node.particles.model_copy(update={"share_pose_graphs": False})})
    shared_seen: list[int] = []
    apart = SemanticGraphMapper(cfg).run(events)
    again = SemanticGraphMapper(per_node)
    for ev in events:
        if again.push(ev):
            shared_seen.append(len(again.particles) - len({id(p.poses) for p in again.particles}))
    again.finish()
    assert max(shared_seen) > 0, "no two particles ever shared a pose graph: the test would prove nothing"
    assert len({id(p.poses) for p in apart.particles}) == len(apart.particles)
    flag = '"share_pose_graphs": '
    shared_json = semantic_map(again, input_digest=DIGEST).to_json()
    assert flag + "true" in shared_json
    assert shared_json.replace(flag + "true", flag + "false") == semantic_map(apart, input_digest=DIGEST).to_json()
    for a, b in zip(again.particles, apart.particles, strict=True):
        assert a.topology.region_of == b.topology.region_of and a.topology.accepted == b.topology.accepted
        np.testing.assert_array_equal(a.est, b.est)
        assert a.cumulative == b.cumulative and len(a.poses.factors) == len(b.poses.factors)


def test_a_particle_adding_a_constraint_to_a_shared_graph_takes_its_own_copy(revisit_run) -> None:
    mapper, _, _ = revisit_run
    parent = mapper.particles[0]
    child = parent.copy(new_id=99, share_poses=True)
    assert child.poses is parent.poses
    mapper.particles.append(child)
    try:
        before = len(parent.poses.factors)
        own_poses(child, mapper.particles)
        assert child.poses is not parent.poses
        child.poses.add_constraint(0, len(mapper.nodes) - 1, np.array([5.0, 5.0, 1.0]), sigmas=np.array([0.01] * 3))
        child.poses.update()
        assert len(parent.poses.factors) == before and len(child.poses.factors) == before + 1
    finally:
        mapper.particles.remove(child)
