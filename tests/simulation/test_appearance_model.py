"""Simulated classifier outputs: arg-max correct with the configured accuracy; proper distributions."""

from __future__ import annotations

import numpy as np

from mapping.simulation.appearance import classifier_output
from mapping.simulation.floor_plan import APPEARANCE_CLASSES
from mapping.simulation.simulator import Tour


def test_accuracy_and_shape() -> None:
    rng = np.random.default_rng(0)
    n = 4000
    outs = [classifier_output("hallway", accuracy=0.8, rng=rng) for _ in range(n)]
    top = [max(o, key=o.get) for o in outs]
    acc = np.mean([t == "hallway" for t in top])
    # Binomial std at n=4000 is 0.0063; 4 sigma.
    assert abs(acc - 0.8) < 0.026
    wrong = [t for t in top if t != "hallway"]
    assert abs(wrong.count("room") / len(wrong) - 0.5) < 0.08  # errors spread over the other classes
    for o in outs[:200]:
        assert list(o) == list(APPEARANCE_CLASSES)
        assert abs(sum(o.values()) - 1.0) < 2e-4
        assert 0.5 <= max(o.values()) <= 0.95


def test_tour_appearance_events_follow_rooms(small_tour: Tour) -> None:
    ev = [e for e in small_tour.events if e.type == "appearance"]
    assert {e.source for e in ev} == {"laser", "camera"}
    pos = small_tour.trajectory.at([e.t for e in ev])
    rooms = small_tour.floor.region_at(pos[:, :2])
    correct = {"laser": [], "camera": []}
    for e, k in zip(ev, rooms):
        correct[e.source].append(max(e.probs, key=e.probs.get) == small_tour.floor.rooms[k].appearance)
    # Accuracies 0.8 and 0.7 by default; ~250 events each: generous 4-sigma bounds.
    assert abs(np.mean(correct["laser"]) - 0.8) < 0.12
    assert abs(np.mean(correct["camera"]) - 0.7) < 0.13


def test_vocabulary_holds_the_paper_labels() -> None:
    from mapping.simulation import CATEGORIES, load_vocabulary

    vocab = load_vocabulary()
    assert sorted(vocab) == sorted(CATEGORIES)
    assert {"hall", "hallway", "corridor", "walkway"} <= set(vocab["hallway"])
    assert {"laboratory", "workshop"} <= set(vocab["lab"])
    assert {"lounge", "break room", "coffee room", "kitchen"} <= set(vocab["lounge"])
    assert {"office", "study"} <= set(vocab["office"])
    assert {"conference room", "meeting room"} <= set(vocab["conference_room"])
    assert {"elevator lobby", "lobby"} <= set(vocab["elevator_lobby"])
    words = [w for ws in vocab.values() for w in ws]
    assert len(words) == len(set(words))  # a word names one category only
