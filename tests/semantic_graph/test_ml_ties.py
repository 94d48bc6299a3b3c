"""Particles tied for the most likely take the map most of them hold (particles.ml_ties_shared_map)."""

from __future__ import annotations

from test_peek_regions import PATH, hall_with_dead_end
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.ml_ties import adopt_tied_majority, map_key
from mapping.filter.peeks import split_off
from mapping.filter.particle import Particle
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import Trace


def _three_copies() -> list[Particle]:
    """Three copies of one mapped particle (one weight), the lowest id with one node split off its region."""
    events, _, _ = drive(hall_with_dead_end(), PATH)
    source = SemanticGraphMapper(SemmapConfig(particles=ParticleConfig(count=1))).run(events).particles[0]
    copies = [source.copy(new_id=k) for k in range(3)]
    region = copies[0].topology.region_of[5]
    split_off(copies[0], [5], trace=Trace())
    assert copies[0].topology.members[copies[0].topology.region_of[5]] == [5] and region in copies[0].topology.members
    return copies


def test_the_tied_particle_with_the_minority_map_takes_the_majority_s() -> None:
    copies = _three_copies()
    assert map_key(copies[0]) != map_key(copies[1]) == map_key(copies[2])
    out = adopt_tied_majority(copies, share_poses=True)
    assert [p.id for p in out] == [0, 1, 2]
    assert map_key(out[0]) == map_key(copies[1])  # the exported particle (lowest id of the tied) holds it now
    assert out[1] is copies[1] and out[2] is copies[2]


def test_a_particle_above_the_others_keeps_its_map() -> None:
    copies = _three_copies()
    copies[0].cumulative += 1.0  # no tie: the most likely particle is the contract's alone
    out = adopt_tied_majority(copies, share_poses=True)
    assert all(a is b for a, b in zip(out, copies, strict=True))
