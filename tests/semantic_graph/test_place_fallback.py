"""The spatial proposal an appearance proposal displaced, matched again when the appearance match fails
(``place_recognition.spatial_fallback``, issue 18; Intel s1's return to the start under place recognition)."""

from __future__ import annotations

from loop_worlds import ring_corridor
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import EdgesProposed, EventLog, MatchChecked

RING_PATH = [(4.0, 1.5), (1.5, 1.5), (1.5, 13.5), (19.5, 13.5), (19.5, 1.5), (1.5, 1.5), (1.5, 6.0)]
# Appearance proposes every region it can (any descriptor distance) and no appearance match passes its submap tests.
REFUSED = {"place_recognition.enabled": True, "place_recognition.max_distance": 1.0,
           "place_recognition.candidates": 10, "place_recognition.submap_fitness": 0.99}  # fmt: skip


def _displaced_closures(options: dict[str, object]) -> tuple[set[tuple[int, int]], int]:
    """The constraints of the particle's end graph made by a spatial match in a round where an appearance match of
    the same region pair (``place+spatial``: the spatial prior proposed it too; every one refused by ``REFUSED``'s
    submap fitness) was tried first, and how many such appearance matches there were."""
    events, _, _ = drive(ring_corridor(), RING_PATH)
    log = EventLog()
    cfg = SemmapConfig(particles=ParticleConfig(count=1, seed=0)).with_overrides({**REFUSED, **options})
    mapper = SemanticGraphMapper(cfg, observers=[log])
    mapper.run(events)
    held = {tuple(f.keys) for f in mapper.particles[0].poses.factors if f.kind == "constraint"}
    rematched: set[tuple[int, int]] = set()
    tried_pairs: set[tuple[int, int]] = set()
    tried = 0
    for e in log.events:
        if isinstance(e, EdgesProposed):
            tried_pairs = set()
        elif isinstance(e, MatchChecked) and e.proposal == "edge":
            if e.source == "place+spatial":
                tried_pairs.add((e.region, e.other))
                tried += 1
            elif e.source == "spatial" and (e.region, e.other) in tried_pairs and e.converged:
                rematched.add((e.ref_node, e.cur_node))
    return rematched & held, tried


def test_a_displaced_spatial_proposal_closes_the_loop_when_its_appearance_match_is_refused() -> None:
    """A ring corridor driven once round: at the return, appearance proposes the start's regions that the spatial
    prior proposes too, its matches converge on the start and every one is refused by the submap tests. Without the
    option nothing else is tried for those region pairs in that round; with it, the spatial proposals are matched
    from the particle's estimate and their closures join the start to the return in the pose graph."""
    before, tried = _displaced_closures({})
    assert tried > 0 and not before
    after, _ = _displaced_closures({"place_recognition.spatial_fallback": True})
    assert after and all(min(k) < 12 and max(k) > 45 for k in after)


def test_the_fallback_is_off_by_default() -> None:
    assert not SemmapConfig().place_recognition.spatial_fallback
