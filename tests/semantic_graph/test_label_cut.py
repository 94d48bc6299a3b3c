"""A spectral cut between places heard as different kinds of place (regions.label_cut_alpha)."""

from __future__ import annotations

from collections import Counter
from dataclasses import replace

from two_room_world import drive, two_rooms

from mapping.config import LanguageConfig, ParticleConfig, RegionConfig, SemmapConfig
from mapping.events import ScanEvent, UtteranceEvent
from mapping.filter.label_cut import label_cut_alpha
from mapping.filter.particle import Particle
from mapping.semantics.factor_graph import FactorGraphSemantics
from mapping.semantic_graph import SemanticGraphMapper

# Round room A, through the door, round room B.
PATH = [(1.5, 1.5), (5.5, 1.5), (5.5, 3.0), (7.5, 3.0), (11.5, 3.0), (11.5, 1.5), (8.0, 1.5)]


def _regions_of_rooms(config: SemmapConfig) -> tuple[Counter[tuple[str, int]], int]:
    events, t, truth = drive(two_rooms()[0], PATH)
    in_a = [k for k in range(len(truth)) if truth[k, 0] < 6.0]
    in_b = [k for k in range(len(truth)) if truth[k, 0] > 7.0]
    said = {float(t[in_a[len(in_a) // 2]]): "this is the kitchen", float(t[in_b[-5]]): "this is the office"}
    narrated = []
    for e in events:
        narrated.append(e)
        for when, text in said.items():
            if isinstance(e, ScanEvent) and abs(e.t - 1e-3 - when) < 1e-9:
                narrated.append(UtteranceEvent(t=e.t + 1e-3, text=text))
    mapper = SemanticGraphMapper(config).run(narrated)
    p = mapper.ml_particle()
    xs = p.est[:, 0]  # the room of a node by its estimated x (the door at x = 6.5; the map starts at the truth)
    out: Counter[tuple[str, int]] = Counter(("A" if x < 6.5 else "B", int(r)) for x, r in zip(xs, p.topology.region_of))
    return out, len(set(p.topology.region_of))


def _split(counts: Counter[tuple[str, int]]) -> bool:
    """Whether no region holds more than two nodes of each room."""
    regions = {r for _, r in counts}
    return all(min(counts[("A", r)], counts[("B", r)]) <= 2 for r in regions)


def test_two_rooms_named_apart_are_cut_apart_only_with_the_option() -> None:
    # eq. 6 with a very large alpha never accepts the spectral cut through the door: both rooms stay one region.
    # With the two rooms heard as a kitchen and an office, the same cut's sides disagree and label_cut_alpha = 1
    # accepts it; without the option the map is the one without language's.
    base = SemmapConfig(particles=ParticleConfig(count=3, seed=0), language=LanguageConfig(enabled=True)).with_overrides(
        {"regions.alpha": 1e9})
    before, n_before = _regions_of_rooms(base)
    after, n_after = _regions_of_rooms(base.with_overrides({"regions.label_cut_alpha": 1.0}))
    assert n_before == 1 and not _split(before), before
    assert n_after >= 2 and _split(after), after


def test_with_label_cut_looks_a_room_misread_alike_is_not_cut_and_a_room_beside_a_corridor_is() -> None:
    # Ten nodes of one particle in one region: the first four heard as an office, all read by the laser as open area
    # (as the varied bed's office_g reads its offices). The heard "office" against the other side's lab-like looks
    # counts as two kinds of place; with label_cut_looks the two sides look alike, so it is one place. Read the
    # other side as a corridor and the cut stays with the option too.
    events, _, _ = drive(two_rooms()[0], PATH[:2])
    p = SemanticGraphMapper(SemmapConfig(particles=ParticleConfig(count=1, seed=0))).run(events).ml_particle()
    nodes = tuple(range(10))

    def particle(other: str) -> Particle:
        layer = FactorGraphSemantics()
        for n in nodes:
            layer.add_node(n, 0)
            look = "open_area" if n < 4 or other == "open_area" else other
            layer.observe_appearance(n, "laser", {look: 0.9, **{a: 0.05 for a in ("room", "hallway", "open_area") if a != look}})
        for n in range(4):
            layer.observe_label(n, "office", 0.8, key=f"utterance:{n}")
        return replace(p, semantics=layer)

    plain = RegionConfig(label_cut_alpha=1.0)
    looks = RegionConfig(label_cut_alpha=1.0, label_cut_looks=True)
    moved = [0, 1, 2, 3]
    assert label_cut_alpha(particle("open_area"), nodes, moved, 100.0, plain) == 1.0
    assert label_cut_alpha(particle("open_area"), nodes, moved, 100.0, looks) == 100.0
    assert label_cut_alpha(particle("hallway"), nodes, moved, 100.0, looks) == 1.0
