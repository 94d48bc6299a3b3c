"""The narrator benchmark's metric (benchmarks/language/narrators.py) on tiny hand-made examples."""

from __future__ import annotations

import pytest

from benchmarks.language.narrators import summarise, tour_gain


def test_tour_gain_is_the_mean_category_difference_in_points() -> None:
    with_acc = {"office": 0.9, "hallway": 0.5, "lounge": 1.0, "_all": 0.99}
    without = {"office": 0.6, "hallway": 0.7, "_all": 0.1}  # lounge not scored without: left out
    assert tour_gain(with_acc, without) == pytest.approx(100 * ((0.9 - 0.6) + (0.5 - 0.7)) / 2)
    with pytest.raises(ValueError, match="no category"):
        tour_gain({"_all": 1.0}, {"_all": 0.5})


def test_summary_names_the_worst_tour_building_and_the_negative_tours() -> None:
    gains = {("A", 0): 10.0, ("A", 1): -2.0, ("A", 2): 4.0, ("B", 0): 1.0, ("B", 1): 2.0, ("B", 2): 3.0}
    s = summarise(gains)
    assert s["tours"] == 6 and s["mean"] == pytest.approx(3.0)
    assert s["per_seed"] == {"0": pytest.approx(5.5), "1": pytest.approx(0.0), "2": pytest.approx(3.5)}
    assert s["per_building"] == {"A": pytest.approx(4.0), "B": pytest.approx(2.0)}
    assert s["worst_tour"] == {"building": "A", "seed": 1, "gain": -2.0}
    assert s["worst_building"] == {"building": "B", "gain": pytest.approx(2.0)}
    assert s["negative"] == ["A/1"]


def test_third_visited_speaks_once_per_three_visited_rooms_inside_them() -> None:
    import numpy as np

    from benchmarks.language.narrators import NARRATORS, narrate_variant
    from mapping.config import SimulationConfig
    from mapping.simulation.generated_floor import generated_floor
    from mapping.simulation.simulator import simulate_tour

    floor = generated_floor(seed=3)
    tour = simulate_tour(floor, config=SimulationConfig(narration_per_room=1.0), rng=np.random.default_rng(3))
    first: dict[int, float] = {}
    for stop in tour.trajectory.stops:
        first.setdefault(stop.room, round(0.5 * (stop.t0 + stop.t1), 6))
    said = narrate_variant(tour, NARRATORS["third_visited"], np.random.default_rng(0))
    assert len(first) >= 6 and len(said) == round(len(first) / 3)
    # Each said mid-dwell at the first stop of a distinct visited room, so in that room (none from a hallway).
    rooms = [next(r for r, t0 in first.items() if t0 == t) for t, _, _ in said]
    assert len(set(rooms)) == len(said)
    for (t, _, _), room in zip(said, rooms):
        assert floor.region_at(tour.trajectory.at([t])[:, :2])[0] == room


def test_dense_every_room_names_every_entered_room_and_keeps_dense_lines() -> None:
    """``dense_every_room``: every room (hallways aside) the robot is in for ≥ 1 s on one visit is some line's
    referent; the added lines are egocentric and said in their room; dense's lines are all kept, and ``dense``
    itself is the tour's narration unchanged."""
    import numpy as np

    from benchmarks.language.narrators import ENTERED_S, NARRATORS, narrate_variant
    from mapping.config import SimulationConfig
    from mapping.simulation.generated_floor import generated_floor
    from mapping.simulation.simulator import simulate_tour

    floor = generated_floor(seed=1)
    tour = simulate_tour(floor, config=SimulationConfig(narration_per_room=1.0), rng=np.random.default_rng(1))
    dense = narrate_variant(tour, NARRATORS["dense"], np.random.default_rng(0))
    assert [(t, text) for t, text, _ in dense] == [(n.t, n.text) for n in tour.narration]
    every = narrate_variant(tour, NARRATORS["dense_every_room"], np.random.default_rng(0))
    assert {(t, text) for t, text, _ in dense} <= {(t, text) for t, text, _ in every}
    grid = np.arange(0.0, tour.trajectory.duration, 0.25)
    region = floor.region_at(tour.trajectory.at(grid)[:, :2])
    entered, run = set(), 0
    for i in range(1, len(grid) + 1):
        if i < len(grid) and region[i] == region[i - 1]:
            run += 1
            continue
        r = int(region[i - 1])
        if r >= 0 and floor.rooms[r].category != "hallway" and run * 0.25 >= ENTERED_S:
            entered.add(floor.rooms[r].id)
        run = 0
    named_by_dense = {rec["referent"] for _, _, rec in dense}
    assert entered - named_by_dense, "the tour must have an entered room dense never names"
    assert entered <= {rec["referent"] for _, _, rec in every}
    ids = {room.id: k for k, room in enumerate(floor.rooms)}
    added = [(t, rec) for t, _, rec in every if (t, rec["text"]) not in {(d[0], d[1]) for d in dense}]
    assert added and all(rec["kind"] == "egocentric" for _, rec in added)
    for t, rec in added:
        assert floor.region_at(tour.trajectory.at([t])[:, :2])[0] == ids[rec["referent"]]
