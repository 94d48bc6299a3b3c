"""The cap on appearance proposals per round (``place_recognition.max_proposals_per_round``, issue 18's speed
clause): at most k appearance matches per proposal round, the nearest by descriptor distance."""

from __future__ import annotations

from loop_worlds import ring_corridor
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import EdgesProposed, EventLog, MatchChecked

RING_PATH = [(4.0, 1.5), (1.5, 1.5), (1.5, 13.5), (19.5, 13.5), (19.5, 1.5), (1.5, 1.5)]
# Appearance proposes every region it can (any descriptor distance).
LOOSE = {"place_recognition.enabled": True, "place_recognition.max_distance": 1.0, "place_recognition.candidates": 10,
         "place_recognition.min_separation": 1}  # fmt: skip


def _place_rounds(options: dict[str, object]) -> list[list[float]]:
    """Per proposal round (with at least one appearance match) of the ring corridor's one particle: the descriptor
    distances of its appearance matches, sorted."""
    events, _, _ = drive(ring_corridor(), RING_PATH)
    log = EventLog()
    cfg = SemmapConfig(particles=ParticleConfig(count=1, seed=0)).with_overrides({**LOOSE, **options})
    SemanticGraphMapper(cfg, observers=[log]).run(events)
    rounds: list[list[float]] = []
    for e in log.events:
        if isinstance(e, EdgesProposed):
            rounds.append([])
        elif isinstance(e, MatchChecked) and e.proposal == "edge" and e.source.startswith("place"):
            assert e.descriptor_distance is not None
            rounds[-1].append(e.descriptor_distance)
    return [sorted(r) for r in rounds if r]


def test_at_most_k_appearance_matches_per_round_the_nearest_kept() -> None:
    """Uncapped, some round matches more than 2 appearance proposals; capped at 2, no round matches more than 2, and
    the first round the cap acts on (the runs agree up to it) keeps the 2 nearest descriptors of the uncapped one."""
    free = _place_rounds({})
    capped = _place_rounds({"place_recognition.max_proposals_per_round": 2})
    first = next(k for k, r in enumerate(free) if len(r) > 2)
    assert all(len(r) <= 2 for r in capped)
    assert capped[:first] == free[:first]
    assert capped[first] == free[first][:2]


def test_the_cap_is_off_by_default() -> None:
    assert SemmapConfig().place_recognition.max_proposals_per_round is None
