"""The Fig. 8 count (benchmarks.language.fig8, shared by the grounding benchmark and the varied bed) on a short
simulated tour: which utterances are cases, which referents are mapped, and named-first as defined."""

from __future__ import annotations

import numpy as np

from benchmarks.language.fig8 import fig8_lines, tour_fig8
from mapping.config import LanguageConfig, ParticleConfig, SemmapConfig, SimulationConfig
from mapping.events import UtteranceEvent
from mapping.io.truth import Truth
from mapping.semantic_graph import SemanticGraphMapper
from mapping.simulation import generated_floor, simulate_tour


def _line(kind: str, referent: str, label: str, landmarks: list[str], landmark_labels: list[str]) -> dict:
    return {"t": 0.0, "text": "", "kind": kind, "relation": None if kind == "egocentric" else "next_to",
            "referent": referent, "landmarks": landmarks, "frame": "map", "referent_label": label,
            "landmark_labels": landmark_labels}


def test_named_label_first_counts_mapped_referents_of_never_labelled_landmarks() -> None:
    tour = simulate_tour(generated_floor(seed=1), config=SimulationConfig(tour_rooms=1, appearance_rate_hz=0.0),
                         rng=np.random.default_rng(1))
    truth = Truth(tour.truth)
    stop = tour.trajectory.stops[0]
    room = truth.at(0.5 * (stop.t0 + stop.t1)).region  # the room visited
    hall = truth.at(0.0).region
    # the only utterance heard: the guide names the visited room "office" mid-dwell (utterance:0)
    events = [e for e in tour.events if e.type != "utterance"] + [UtteranceEvent(t=0.5 * (stop.t0 + stop.t1),
                                                                                 text="we are in the office")]
    order = {"odometry": 0, "scan": 1, "image": 2, "appearance": 3, "utterance": 4}
    events.sort(key=lambda e: (e.t, order[e.type]))
    cfg = SemmapConfig(particles=ParticleConfig(count=2, seed=1), language=LanguageConfig(enabled=True))
    mapper = SemanticGraphMapper(cfg).run(events)
    unvisited = next(r.id for r in tour.floor.rooms if r.id not in {room, hall} and r.category != "hallway")
    lines = [
        _line("egocentric", room, "office", [], []),
        _line("allocentric", room, "office", [hall], ["corridor"]),  # hit: "office" is first in its region
        _line("allocentric", room, "kitchen", [hall], ["corridor"]),  # miss: another label is first
        _line("allocentric", unvisited, "office", [room], ["office"]),  # no case: its landmark was named
        _line("allocentric", unvisited, "lab", [hall], ["corridor"]),  # case, referent never entered
    ]
    labels = {r.id: "corridor" if r.id == hall else "office" if r.id == room else f"w{r.index}" for r in tour.floor.rooms}
    f = tour_fig8(mapper, lines, truth, labels)
    assert (f["cases"], f["mapped"], f["named_first"], f["fraction"]) == (3, 2, 1, 0.5)
    # the miss: the kitchen line was never heard, so no factor of it is on the region; the unentered one has no node
    assert f["misses"]["not_grounded_on_referent"] == 1 and f["misses"]["referent_unentered"] == 1
    assert sum(f["misses"].values()) == 2

    # the varied bed's report carries it per tour, pooled and at the worst tour
    rows = [{"variant": "baseline", "building": b, "seed": 0, "fig8_dense": g} for b, g in
            (("a", f), ("b", {**f, "cases": 2, "mapped": 2, "named_first": 2, "fraction": 1.0}))]
    text = "\n".join(fig8_lines(rows, ("dense",)))
    assert "| dense | **pooled (2 tours)** | | | 5 | 4 | 3 | 75 |" in text
    assert "worst 50 (a/0)" in text


def test_each_mapped_case_says_why_its_clause_attached_nothing_or_that_it_did() -> None:
    """A heard allocentric line about the visited room, its landmark the hall (mapped, never labelled: the paper's
    Fig. 8 case): its clause_diagnosis record says what the ML particle's grounding did on the referent's region,
    and the report counts it (named first, the paper's case, one cause)."""
    from benchmarks.language.fig8 import ATTACH_CAUSES, clause_lines

    tour = simulate_tour(generated_floor(seed=1), config=SimulationConfig(tour_rooms=1, appearance_rate_hz=0.0),
                         rng=np.random.default_rng(1))
    truth = Truth(tour.truth)
    stop = tour.trajectory.stops[0]
    t = 0.5 * (stop.t0 + stop.t1)
    room, hall = truth.at(t).region, truth.at(0.0).region
    said = ["we are in the office", "the lab is next to the corridor"]
    events = [e for e in tour.events if e.type != "utterance"] + [UtteranceEvent(t=t + 0.1 * k, text=x)
                                                                   for k, x in enumerate(said)]
    order = {"odometry": 0, "scan": 1, "image": 2, "appearance": 3, "utterance": 4}
    events.sort(key=lambda e: (e.t, order[e.type]))
    cfg = SemmapConfig(particles=ParticleConfig(count=2, seed=1), language=LanguageConfig(enabled=True))
    mapper = SemanticGraphMapper(cfg).run(events)
    lines = [_line("egocentric", room, "office", [], []), {**_line("allocentric", room, "lab", [hall], ["corridor"]),
                                                            "text": said[1]}]
    labels = {r.id: "corridor" if r.id == hall else "office" if r.id == room else f"w{r.index}" for r in tour.floor.rooms}
    f = tour_fig8(mapper, lines, truth, labels)
    (c,) = f["clauses"]
    assert c["cause"] in ATTACH_CAUSES and (c["cause"] == "attached") == (c["rho_on_referent"] > 0.0)
    assert c["landmark_rooms_regions"][0] and c["referent_candidate"]
    assert f["attach_causes"] == {c["cause"]: 1}
    text = "\n".join(clause_lines([{"variant": "baseline", "building": "a", "seed": 0, "fig8_dense": f}], "dense"))
    hit = int(c["named_first"])
    assert f"| **pooled (1 tours)** | | 1 | {hit} |" in text and f"| 1 / {hit} / " in text
