"""edges.finish_proposals: every region draws its edges once more at the end of the tour (opt-in)."""

from __future__ import annotations

from two_room_world import drive, two_rooms

from mapping.config import EdgeProposalConfig, ParticleConfig, RegionConfig, SemmapConfig
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import EdgesProposed, MapperEvent
from test_semantic_graph import REVISIT_PATH


def _run(events, finish: str):  # type: ignore[no-untyped-def]
    """The run, its final rounds (particle, region, merge, the particle's regions and current region at the call)
    and each particle's (current region, regions) before them."""
    cfg = SemmapConfig(
        particles=ParticleConfig(count=4, seed=0), regions=RegionConfig(alpha=20.0),
        edges=EdgeProposalConfig(finish_proposals=finish),
    )
    rounds: list[tuple[int, int, bool, frozenset[int], int]] = []

    def watch(ev: MapperEvent) -> None:  # the end-of-tour proposal rounds, as each starts
        if isinstance(ev, EdgesProposed) and ev.at_finish:
            topo = mapper.particles[ev.particle].topology
            rounds.append((ev.particle, ev.region, ev.merge, frozenset(topo.members), topo.current_region))

    mapper = SemanticGraphMapper(cfg, observers=[watch])
    for ev in events:
        mapper.push(ev)
    before = {p.id: (p.topology.current_region, set(p.topology.members)) for p in mapper.particles}
    mapper.finish()
    return mapper, rounds, before


def test_finish_edges_proposes_from_every_region_and_only_adds_edges() -> None:
    occ, _ = two_rooms()
    events, _, _ = drive(occ, REVISIT_PATH, seed=1)
    off, off_rounds, before = _run(events, "current")
    on, on_rounds, before_on = _run(events, "edges")
    assert before_on == before  # the option changes nothing before the end of the tour
    # Default: one round per particle, from its current region, with the merge test.
    assert [(i, r, m) for i, r, m, *_ in off_rounds] == [(i, cur, True) for i, (cur, _) in before.items()]
    assert on_rounds[: len(off_rounds)] == off_rounds
    # "edges": then, particle by particle, a round without merge test from every other region.
    extra = on_rounds[len(off_rounds):]
    assert extra, "the tour has more than one region"
    for i in before:
        mine = [(r, m, regions, cur) for j, r, m, regions, cur in extra if j == i]
        regions, cur = mine[0][2], mine[0][3]
        assert [(r, m) for r, m, *_ in mine] == [(r, False) for r in sorted(regions) if r != cur]
    for p, q in zip(off.particles, on.particles):
        # "edges" runs after the default round of every particle and never merges: the same regions,
        # the same nodes in them, and at least the same region edges.
        assert q.id == p.id and q.topology.region_of == p.topology.region_of
        assert q.topology.adjacency() >= p.topology.adjacency()
        assert q.merges == p.merges and q.edges_tried >= p.edges_tried
