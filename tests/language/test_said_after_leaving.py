"""An egocentric utterance said just after leaving a room is about that room (issue 19 item 4, "said after leaving").

A guide (or a speech pipeline) that lags says "we are in the conference room" two seconds after the robot walked out
into the hallway. The paper's grounding labels the hallway node where the words were said; the grounding weighs the
place just left against the current one by how well each fits the word and labels the room (or spreads), never the
hallway alone (``egocentric_lag_m``, 3 m by default; the paper's grounding is ``egocentric_lag_m = 0``).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from mapping.config import LanguageConfig, ParticleConfig, SemmapConfig
from mapping.events import UtteranceEvent
from mapping.io.sources import open_events
from mapping.io.truth import read_truth
from mapping.language.grounding import ground_parse
from mapping.language.parser import parse_utterance
from mapping.semantic_graph import SemanticGraphMapper
from tests.language.test_grounding import HALL, ROOM, build, idx, room

#: The grounding with a place just left as a candidate referent (3 m of path, the measured setting; off by default).
LAG = LanguageConfig(egocentric_lag_m=3.0)


def _late_tour(folder: Path) -> tuple[list, str, float]:
    """The tour's events with its first egocentric utterance moved to 2 s after the robot left the room it was said
    in; the room's truth id and the new time."""
    truth = read_truth(folder / "truth.jsonl")
    lines = [json.loads(x) for x in (folder / "narration_truth.jsonl").read_text().splitlines() if x.strip()]
    said = next(n for n in lines if n["kind"] == "egocentric")
    after = [r for r in truth.records if r.t >= said["t"]]
    t = next(r.t for r in after if r.region != said["referent"]) + 2.0  # 2 s after the visit ends
    assert truth.at(t).region != said["referent"] and truth.at(t).region.startswith("R")
    events = []
    for e in open_events(folder):
        if isinstance(e, UtteranceEvent):
            if e.text != said["text"]:
                events.append(e)
            continue
        if e.t > t and not any(isinstance(x, UtteranceEvent) and x.text == said["text"] for x in events):
            events.append(UtteranceEvent(t=t, text=said["text"]))
        events.append(e)
    return events, said["referent"], t


def test_said_two_seconds_after_leaving_labels_the_room_not_the_hallway(small_tour: Callable[[int], Path]) -> None:
    folder = small_tour(3)
    events, referent, t = _late_tour(folder)
    truth = read_truth(folder / "truth.jsonl")
    floor = {r["id"]: r["category"] for r in json.loads((folder / "floor.json").read_text())["rooms"]}
    assert floor[truth.at(t).region] == "hallway" and floor[referent] == "lounge"  # "we are in the lounge"

    def mass(language: LanguageConfig) -> dict[str, float]:
        """The utterance's P(Φ = 1) on nodes truly in the room and elsewhere, mean over the particles."""
        mapper = SemanticGraphMapper(SemmapConfig(particles=ParticleConfig(count=2, seed=0), language=language))
        for e in events:
            mapper.push(e)
        mapper.finish()
        k = next(i for i, (e, _) in enumerate(mapper.utterances) if e.t == t)
        on = {"room": 0.0, "other": 0.0}
        for p in mapper.particles:
            for _, node, _, rho in p.semantics.label_factors(f"utterance:{k}"):
                on["room" if truth.at(mapper.nodes[node].t).region == referent else "other"] += rho / len(mapper.particles)
        return on

    on = mass(LAG)
    assert on["room"] >= 0.4, on  # the room gets the label (all of it, or half when it is spread)
    assert on["other"] < on["room"], on  # never the hallway alone
    paper = mass(LanguageConfig(egocentric_lag_m=0.0))
    assert paper["room"] == 0.0 and paper["other"] == pytest.approx(0.8), paper  # what the paper's grounding does: all of it on the hallway


def _room_then_hall(split: bool, hall: dict[str, float] = HALL):  # type: ignore[no-untyped-def]
    """Room nodes 0-2 then hallway nodes 3-4 walking east, in two regions or (``split`` False) one region holding
    both (the segmentation has not cut the room off yet)."""
    layout = {"room": ([(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)], ROOM), "hall": ([(3.5, 0.0), (4.5, 0.0)], hall)}
    p, ids = build(layout)
    if not split:  # one region holding both (the cut comes later)
        p.topology.merge(ids["room"], ids["hall"])
        p.semantics.merge(ids["room"], ids["hall"])
    return p, ids


def test_the_place_just_left_takes_the_label_when_it_fits_better() -> None:
    """"this is the office" said at hallway node 4, 2.5 m of path after room node 2. In one region or two, most of
    the label goes on room node 2 (an office-looking place just left), the hallway node keeps a share that shrinks
    with how clearly it looks like a hallway (here, at 0.8 hallway, about a third of the room's); with
    ``egocentric_lag_m = 0`` (the paper) all of it stays on node 4."""
    for split in (False, True):
        p, ids = _room_then_hall(split)
        out = ground_parse(p, parse_utterance("this is the office"), node=4, key="u", cfg=LAG)
        nodes = {n: rho for _, n, _, rho in p.semantics.label_factors("u")}
        assert set(nodes) <= {2, 4} and nodes[2] >= 0.5 and nodes.get(4, 0.0) < 0.3, (split, nodes)
        assert out[0].regions[p.topology.region_of[2]] == max(nodes.values())
        # a clearer hallway keeps nothing (its share falls below abstain_below)
        p, ids = _room_then_hall(split, hall={"hallway": 0.95, "room": 0.025, "open_area": 0.025})
        ground_parse(p, parse_utterance("this is the office"), node=4, key="u", cfg=LAG)
        assert [n for _, n, _, _ in p.semantics.label_factors("u")] == [2], split
        p, _ = _room_then_hall(split)
        ground_parse(p, parse_utterance("this is the office"), node=4, key="u",
                     cfg=LanguageConfig(egocentric_lag_m=0.0))
        assert [(n, rho) for _, n, _, rho in p.semantics.label_factors("u")] == [(4, 0.8)]


def test_said_in_the_room_stays_on_the_room() -> None:
    """Said in the room after walking in from the hallway: the hallway behind fits "kitchen" worse, so the
    grounding is the paper's (one factor, P(Φ=1) = 0.8, on the node where it was said)."""
    p, ids = build({"hall": ([(-2.0, 0.0), (-1.0, 0.0)], HALL), "room": ([(0.0, 0.0), (1.0, 0.0)], ROOM)})
    before = {r: p.semantics.label_distribution(r) for r in ids.values()}
    ground_parse(p, parse_utterance("this is the kitchen"), node=3, key="u", cfg=LAG)
    assert p.semantics.label_factors("u") == ((False, 3, "kitchen", 0.8),)
    assert np.array_equal(p.semantics.label_distribution(ids["hall"]), before[ids["hall"]])
    assert p.semantics.label_distribution(ids["room"])[idx(p, "kitchen")] > before[ids["room"]][idx(p, "kitchen")]


def test_two_rooms_that_fit_alike_share_the_label() -> None:
    """Walked from one room straight into another that looks a little less like an office: "this is the office"
    spreads, about half each, rather than give either room all of it."""
    weak = {"room": 0.6, "hallway": 0.2, "open_area": 0.2}
    p, ids = build({"a": (room(0.0, 0.0), ROOM), "b": ([(1.5, 0.5), (2.5, 0.5)], weak)})
    ground_parse(p, parse_utterance("this is the office"), node=5, key="u", cfg=LAG)
    rho = {p.topology.region_of[n]: r for _, n, _, r in p.semantics.label_factors("u")}
    assert set(rho) == {ids["a"], ids["b"]} and all(0.3 <= r <= 0.5 for r in rho.values()), rho
