"""The mapper's read model (mapping/snapshot.py): what it holds equals the particles it was built from, it cannot be
changed, an earlier snapshot stays as it was while the mapper goes on, and it is built once per mapper step."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from two_room_world import drive, two_rooms

from mapping.config import ParticleConfig, RegionConfig, SemmapConfig
from mapping.map_export import semantic_map, trajectory
from mapping.semantic_graph import SemanticGraphMapper
from mapping.snapshot import MapSnapshot, topology_signature

DIGEST = "sha256:" + "0" * 64
PATH = [(1.5, 1.5), (4, 3), (5.5, 3), (8, 3), (11.5, 2.5), (11.5, 4.5), (8.5, 4.5), (8, 3), (4, 3), (1.5, 2.0)]


@pytest.fixture(scope="module")
def events():  # type: ignore[no-untyped-def]
    occ, _ = two_rooms()
    return drive(occ, PATH)[0]


def _mapper() -> SemanticGraphMapper:
    return SemanticGraphMapper(SemmapConfig(particles=ParticleConfig(count=6, seed=0), regions=RegionConfig(alpha=20.0)))


def _plain(snap: MapSnapshot) -> list[object]:
    """Everything a snapshot holds, as plain Python values (to compare two moments)."""
    return [
        snap.version, [(n.id, n.t, n.points.tolist()) for n in snap.nodes], snap.ml_index, snap.ess_history,
        snap.resamples,
        [(p.id, p.weight, p.log_weight, p.poses.tolist(), p.region_of, p.region_edges, p.signature, p.edges_tried,
          p.edges_accepted, p.merges, [(r.id, r.nodes, r.category.tolist(), r.labels.tolist()) for r in p.regions])
         for p in snap.particles],
    ]  # fmt: skip


def test_snapshot_holds_what_the_particles_hold(events) -> None:  # type: ignore[no-untyped-def]
    mapper = _mapper().run(events)
    snap = mapper.snapshot()
    assert len(snap.nodes) == len(mapper.nodes) > 20 and len(snap.particles) == len(mapper.particles)
    weights = mapper.weights()
    for i, (s, p) in enumerate(zip(snap.particles, mapper.particles)):
        assert s.id == p.id and s.weight == float(weights[i]) and s.log_weight == p.cumulative
        assert np.array_equal(s.poses, p.est) and s.region_of == tuple(p.topology.region_of)
        assert s.region_edges == tuple(sorted(p.topology.adjacency()))
        assert [r.id for r in s.regions] == p.topology.regions()
        for r in s.regions:
            assert list(r.nodes) == p.topology.members[r.id]
            assert np.array_equal(r.category, p.semantics.category_distribution(r.id))
            assert np.array_equal(r.labels, p.semantics.label_distribution(r.id))
    assert snap.ml.id == mapper.ml_particle().id
    # The exporters read the snapshot: the same document and trajectory from the mapper or its snapshot.
    assert semantic_map(snap, input_digest=DIGEST).to_json() == semantic_map(mapper, input_digest=DIGEST).to_json()
    assert np.array_equal(trajectory(snap).poses, trajectory(mapper).poses)


def test_snapshot_cannot_be_changed(events) -> None:  # type: ignore[no-untyped-def]
    mapper = _mapper()
    for ev in events[: len(events) // 2]:
        mapper.push(ev)
    snap = mapper.snapshot()
    p, r, n = snap.ml, snap.ml.regions[0], snap.nodes[-1]
    for obj, name in ((snap, "version"), (p, "poses"), (r, "nodes"), (n, "points"), (snap.scans, "count")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, name, None)
    scans = snap.scans.poses()
    for a in (p.poses, r.category, r.labels, n.points, scans.t, scans.node, scans.relative, scans.registered):
        with pytest.raises(ValueError, match="read-only"):
            a[...] = 0
    assert isinstance(snap.particles, tuple) and isinstance(p.regions, tuple) and isinstance(p.region_of, tuple)


def test_an_earlier_snapshot_stays_as_it_was(events) -> None:  # type: ignore[no-untyped-def]
    mapper = _mapper()
    half = len(events) // 2
    for ev in events[:half]:
        mapper.push(ev)
    early = mapper.snapshot()
    before = _plain(early)
    scans_before = trajectory(early)
    for ev in events[half:]:
        mapper.push(ev)
    mapper.finish()
    late = mapper.snapshot()
    assert len(late.nodes) > len(early.nodes) and late.version > early.version
    assert _plain(early) == before
    assert np.array_equal(trajectory(early).poses, scans_before.poses)
    assert late.nodes[: len(early.nodes)] == early.nodes  # nodes never change: the later snapshot shares them


def test_built_once_per_mapper_step(events) -> None:  # type: ignore[no-untyped-def]
    mapper = _mapper()
    assert mapper.snapshot() is mapper.snapshot() and not mapper.snapshot().nodes
    stepped = between = 0
    for ev in events[:80]:
        before = mapper.snapshot()
        made = mapper.push(ev)
        after = mapper.snapshot()
        assert after is mapper.snapshot()  # asked again without a push: the same object
        if made:  # a node: every particle changed, read again
            stepped += 1
            assert after.version == before.version + 1 and after.particles is not before.particles
        else:  # odometry or a scan between nodes: no particle changed, only the scan track may grow
            assert after.version == before.version and after.particles is before.particles
            assert (after is before) == (after.scans.count == before.scans.count)
            between += after is not before
    assert stepped > 3 and between > 3
    mapper.finish()
    assert mapper.snapshot().version == after.version + 1


def test_topology_signature_names_the_topology_up_to_region_ids() -> None:
    a = topology_signature((0, 0, 1, 1, 2), ((0, 1), (1, 2), (0, 2)))
    assert a == topology_signature((5, 5, 3, 3, 9), ((3, 5), (9, 3), (5, 9)))  # the same G, other region ids
    assert a != topology_signature((0, 0, 1, 1, 2), ((0, 1), (1, 2)))  # one edge fewer
    assert a != topology_signature((0, 1, 1, 1, 2), ((0, 1), (1, 2), (0, 2)))  # node 1 in another region
    assert topology_signature((), ()) == topology_signature((), ())
