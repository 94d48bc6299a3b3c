"""Relation models on small exact layouts: the region that really is in the relation scores above one that is not."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mapping.language import CANONICAL_RELATIONS
from mapping.language.relations import Figures, Shape, corridor_chain, corridor_shape, score


def room(x: float, y: float) -> np.ndarray:
    """Four nodes of a small room around (x, y)."""
    return np.array([[x - 0.5, y - 0.5], [x + 0.5, y - 0.5], [x + 0.5, y + 0.5], [x - 0.5, y + 0.5]])


# T-junction layout: hallway H along +x at y = 0 (x = 0..20), robot at its west end facing east.
H = np.column_stack([np.arange(0.0, 21.0), np.zeros(21)])
ROOMS = {
    "A": room(5, 3.5),  # north side, x = 5
    "B": room(5, -3.5),  # south side, opposite A
    "C": room(15, 3.5),  # north side, further along
    "D": room(23, 0),  # at the east end of the hall
    "E": room(-4, 0),  # behind the robot
    "F": room(1, 3.5),  # north side, next to the robot
    "G": room(10, 14),  # far from the hall
}
ROBOT = np.array([0.0, 0.0, 0.0])


def scores(relation: str, names: list[str], landmarks: list[np.ndarray | None], *, viewer: np.ndarray = ROBOT,
           halls: bool = False, adjacent: list[bool] | None = None) -> dict[str, float]:
    figs = Figures.of([ROOMS[n] for n in names])
    lms = [None if lm is None else Shape.of(lm) for lm in landmarks]
    adj = None if adjacent is None else np.array(adjacent)
    got = score(relation, figs, lms, viewer, halls=[(Shape.of(H), 1.0)] if halls else [], adjacent=adj)
    assert got.shape == (len(names),) and np.all((got >= 0) & (got <= 1))
    return dict(zip(names, got.tolist()))


def test_down_the_hall() -> None:
    s = scores("down", ["C", "F", "G", "A"], [H])
    assert s["C"] > 0.5 and s["A"] > 0.5
    assert s["C"] > 3 * s["F"]  # F is beside the robot, not down the hall
    assert s["G"] < 0.01  # not beside the hall at all
    # A room-shaped landmark is no corridor: "down the lab" means little.
    assert scores("down", ["C"], [ROOMS["A"]])["C"] < 0.2


def test_at_end_of_the_hall() -> None:
    s = scores("at_end_of", ["D", "A", "E"], [H])
    assert s["D"] > 0.8 and s["D"] > 5 * s["A"]
    assert s["E"] > s["A"]  # the west end is an end too


def test_across_from_needs_the_opposite_side_of_a_corridor() -> None:
    s = scores("across_from", ["A", "C", "F"], [ROOMS["B"]], halls=True)
    assert s["A"] > 0.5 and s["A"] > 5 * s["C"] and s["A"] > 3 * s["F"]


def test_across_the_hall_from_the_robot() -> None:
    viewer = np.array([5.0, -3.5, np.pi / 2])  # in room B, facing north
    s = scores("across", ["A", "C", "B"], [H], viewer=viewer)
    assert s["A"] > 0.5 and s["A"] > 10 * s["C"]


def test_past_is_further_along_the_same_bearing() -> None:
    s = scores("past", ["C", "B", "E"], [ROOMS["A"]])
    assert s["C"] > 0.4 and s["C"] > 10 * s["B"] and s["C"] > 10 * s["E"]
    # A landmark behind the robot: nothing is "past" it ahead.
    assert scores("past", ["C"], [ROOMS["E"]])["C"] < 0.05


@pytest.mark.parametrize(("relation", "yes", "no", "x"), [
    ("left_of", "A", "B", 5.0), ("right_of", "B", "A", 5.0), ("behind", "E", "A", 5.0), ("in_front_of", "D", "B", 12.0),
])
def test_robot_frame_relations(relation: str, yes: str, no: str, x: float) -> None:
    s = scores(relation, [yes, no], [None], viewer=np.array([x, 0.0, 0.0]))
    assert s[yes] > 0.3 and s[yes] > 5 * s[no]


def test_projective_relations_fade_beyond_the_guides_range() -> None:
    s = scores("left_of", ["A", "G"], [None], viewer=np.array([5.0, 0.0, 0.0]))
    assert s["A"] > 5 * s["G"]


def test_left_of_a_landmark_is_viewer_relative() -> None:
    ROOMS["K"], ROOMS["L"], ROOMS["M"] = room(10, 0), room(10, 4), room(10, -4)
    s = scores("left_of", ["L", "M"], [ROOMS["K"]])  # facing K (east): left is north
    assert s["L"] > 5 * s["M"]
    s = scores("behind", ["D", "F"], [ROOMS["K"]])  # beyond K from the robot
    assert s["D"] > 5 * s["F"]


def test_between_near_far_next_to() -> None:
    ROOMS["N1"], ROOMS["N2"], ROOMS["N3"] = room(0, 3.5), room(5, 3.5), room(10, 3.5)
    s = scores("between", ["N2", "N3", "B"], [ROOMS["N1"], ROOMS["N3"]])
    assert s["N2"] > 0.8 and s["N3"] < 0.1 and s["B"] < 0.5 * s["N2"]
    s = scores("near", ["N2", "N3"], [ROOMS["N1"]])
    assert s["N2"] > s["N3"] and s["N2"] > 0.3
    s = scores("far_from", ["N2", "G"], [ROOMS["N1"]])
    assert s["G"] > 0.7 and s["N2"] < 0.2
    s = scores("next_to", ["N2", "N3"], [ROOMS["N1"]], adjacent=[True, False])
    assert s["N2"] > 0.8 and s["N3"] < 0.2


def test_through_a_room_to_the_one_behind_it() -> None:
    ROOMS["T1"], ROOMS["T2"] = room(5, 8), room(15, 8)  # T1 is reached through A
    s = scores("through", ["T1", "T2"], [ROOMS["A"]], adjacent=[True, False])
    assert s["T1"] > 0.5 and s["T1"] > 3 * s["T2"]


def test_around_is_near_and_off_the_line_of_sight() -> None:
    s = scores("around", ["F", "D", "G"], [ROOMS["A"]])
    assert s["F"] > 2 * s["D"] and s["F"] > 10 * s["G"]


def test_in_is_containment() -> None:
    big = np.vstack([room(5, 3.5), room(6, 3.5)])
    figs = Figures.of([room(5, 3.5), room(15, 3.5)])
    got = score("in", figs, [Shape.of(big)], ROBOT)
    assert got[0] == 1.0 and got[1] == 0.0


def test_a_region_is_never_related_to_itself() -> None:
    figs = Figures.of([ROOMS["A"]])
    for rel in CANONICAL_RELATIONS:
        if rel != "in":
            lms = [Shape.of(ROOMS["A"])] * (2 if rel == "between" else 1)
            assert score(rel, figs, lms, ROBOT, same=np.array([True]), halls=[(Shape.of(H), 1.0)])[0] == 0.0


def _rot(xy: np.ndarray, a: float, t: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return xy @ np.array([[c, s], [-s, c]]) + t


@settings(max_examples=25, deadline=None)
@given(st.floats(-np.pi, np.pi), st.floats(-50, 50), st.floats(-50, 50), st.sampled_from(CANONICAL_RELATIONS))
def test_scores_are_invariant_to_moving_world_and_robot_together(a: float, tx: float, ty: float, rel: str) -> None:
    t = np.array([tx, ty])
    names = ["B", "C", "E", "F"]
    lms = [H] if rel in ("down", "at_end_of", "across") else [ROOMS["A"], ROOMS["G"]] if rel == "between" else [ROOMS["A"]]

    def run(move: bool) -> np.ndarray:
        f = (lambda xy: _rot(xy, a, t)) if move else (lambda xy: xy)
        viewer = np.array([*f(ROBOT[None, :2])[0], ROBOT[2] + (a if move else 0.0)])
        figs = Figures.of([f(ROOMS[n]) for n in names])
        return score(rel, figs, [Shape.of(f(x)) for x in lms], viewer, halls=[(Shape.of(f(H)), 1.0)])

    assert np.allclose(run(False), run(True), atol=1e-6)


def test_left_and_right_swap_under_reflection() -> None:
    names = ["A", "B", "C", "F"]
    mirror = np.array([1.0, -1.0])
    viewer = np.array([5.0, 0.0, 0.0])
    left = score("left_of", Figures.of([ROOMS[n] for n in names]), [None], viewer)
    right = score("right_of", Figures.of([ROOMS[n] * mirror for n in names]), [None], viewer)
    assert left.max() > 0.5
    assert np.allclose(left, right)


@settings(max_examples=30, deadline=None)
@given(st.floats(-20, 20), st.floats(-20, 20))
def test_between_is_symmetric_in_its_landmarks(x: float, y: float) -> None:
    figs = Figures.of([room(x, y), ROOMS["C"]])
    a, b = Shape.of(ROOMS["E"]), Shape.of(ROOMS["D"])
    assert np.allclose(score("between", figs, [a, b], ROBOT), score("between", figs, [b, a], ROBOT))


@given(st.floats(0.0, 30.0), st.floats(0.1, 10.0))
def test_near_falls_with_distance(d: float, extra: float) -> None:
    lm = Shape.of(room(0.0, 0.0))
    s = score("near", Figures.of([room(d, 0.0), room(d + extra, 0.0)]), [lm], ROBOT)
    assert s[0] >= s[1]


# The same hall cut by the segmentation into two regions at x = 10.5 (a common over-segmentation).
P1 = H[H[:, 0] <= 10.0]
P2 = H[H[:, 0] >= 11.0]
JUNCTION = room(10.5, 3.5)  # a room beside the cut, in the middle of the real hall


def test_corridor_chain_joins_collinear_pieces_only() -> None:
    pieces = [Shape.of(P2), Shape.of(JUNCTION), Shape.of(H + [0.0, 8.0]), Shape.of(P2 + [15.0, 0.0])]
    # P2 continues P1; the room (nodes 3 m off the axis), a parallel corridor and a collinear piece 15 m
    # further (not touching the chain) do not.
    assert corridor_chain(Shape.of(P1), pieces) == [0]
    # Grown transitively: P2 shifted 15 m touches nothing until P2 is in.
    far = np.column_stack([np.arange(21.0, 30.0), np.zeros(9)])
    assert corridor_chain(Shape.of(P1), [Shape.of(far), Shape.of(P2)]) == [1, 0]
    # A room-shaped landmark has no chain.
    assert corridor_chain(Shape.of(ROOMS["A"]), [Shape.of(P2)]) == []


def test_end_of_a_cut_hall_is_the_end_of_the_whole_corridor() -> None:
    figs = Figures.of([ROOMS["D"], JUNCTION])
    p1 = Shape.of(P1)
    whole = corridor_shape(p1, [Shape.of(P2)])
    piece_only = score("at_end_of", figs, [p1], ROBOT)
    joined = score("at_end_of", figs, [p1], ROBOT, corridor=whole)
    assert piece_only[1] > piece_only[0]  # the wrong answer the piece alone gives: the cut looks like an end
    assert joined[0] > 0.8 and joined[0] > 5 * joined[1]
    # The joined corridor scores exactly as the uncut hall.
    np.testing.assert_allclose(joined, score("at_end_of", figs, [Shape.of(H)], ROBOT), atol=1e-6)


def test_down_a_cut_hall_reaches_beyond_the_piece() -> None:
    figs = Figures.of([ROOMS["C"], ROOMS["F"]])  # C at x = 15, beside P2; F beside the robot
    p1 = Shape.of(P1)
    joined = score("down", figs, [p1], ROBOT, corridor=corridor_shape(p1, [Shape.of(P2)]))
    assert score("down", figs, [p1], ROBOT)[0] < 0.2  # the piece alone ends before C
    assert joined[0] > 0.5 and joined[0] > 3 * joined[1]


# --- door geometry: relations about the doorway are measured where a region meets the corridor ----------


def test_a_rooms_door_is_the_middle_of_its_front_onto_the_corridor() -> None:
    doors = Figures.of([ROOMS["A"], ROOMS["B"]]).doors(Shape.of(H))
    # A's front onto the hall is its two southern nodes (4.5, 3) and (5.5, 3), its door on the hall's edge 1 m
    # north of the hall's centre line; B's the same to the south
    assert np.allclose(doors[0], [5.0, 1.0]) and np.allclose(doors[1], [5.0, -1.0])


def _corridor_scores(relation: str, names: list[str], landmarks: list[np.ndarray], *, doors: bool) -> dict[str, float]:
    figs = Figures.of([ROOMS[n] for n in names])
    hall = Shape.of(H)
    got = score(relation, figs, [Shape.of(lm) for lm in landmarks], ROBOT, halls=[(hall, 1.0)] if doors else [],
                robot_corridor=hall if doors else None, doors=doors)
    return dict(zip(names, got.tolist()))


def test_past_is_measured_at_the_doors_along_the_robots_corridor() -> None:
    # Robot at the hall's west end facing east. L's door (5, 1) is ahead; R, on the other side, opens onto the
    # hall at (12, −1), on about the same bearing (11° and −5°) and further: past L. Their centroids are 56° apart.
    ROOMS["PL"], ROOMS["PR"], ROOMS["PN"] = room(5, 3.5), room(12, -3.5), room(3, -3.5)
    with_doors = _corridor_scores("past", ["PR", "PN"], [ROOMS["PL"]], doors=True)
    centroids = _corridor_scores("past", ["PR", "PN"], [ROOMS["PL"]], doors=False)
    assert with_doors["PR"] > 0.3 and with_doors["PR"] > 10 * centroids["PR"]
    assert with_doors["PN"] < 0.05  # before the landmark's door, not past it


def test_between_two_rooms_on_one_side_includes_a_room_across_the_hall() -> None:
    # A and B open north onto the hall at x = 3 and x = 13; S opens south at x = 8: between them along the hall.
    ROOMS["BA"], ROOMS["BB"], ROOMS["BS"], ROOMS["BX"] = room(3, 3.5), room(13, 3.5), room(8, -3.5), room(19, -3.5)
    with_doors = _corridor_scores("between", ["BS", "BX", "G"], [ROOMS["BA"], ROOMS["BB"]], doors=True)
    centroids = _corridor_scores("between", ["BS"], [ROOMS["BA"], ROOMS["BB"]], doors=False)
    assert with_doors["BS"] > 0.2 and centroids["BS"] < 0.01
    assert with_doors["BX"] < 0.01 and with_doors["G"] < 0.01  # beyond B along the hall; off the hall


def test_the_corridor_a_relation_runs_along_is_not_its_referent() -> None:
    # the hall's own nodes lie "between" A's and C's doors and "past" A from the robot; it is the reference
    figs = Figures.of([H, ROOMS["C"]])
    hall = Shape.of(H)
    for relation, lms in (("between", [ROOMS["A"], ROOMS["D"]]), ("past", [ROOMS["A"]]),
                          ("across_from", [ROOMS["B"]])):
        got = score(relation, figs, [Shape.of(lm) for lm in lms], ROBOT, halls=[(hall, 1.0)], robot_corridor=hall)
        assert got[0] == 0.0, relation


def test_at_end_of_uses_the_door_of_a_long_room() -> None:
    # A long room beside the hall's east end: its nodes reach back to x = 10, its door onto the hall is at x ≈ 19.
    long_room = np.column_stack([np.linspace(10.0, 19.0, 10), np.full(10, 4.0)])
    long_room = np.vstack([long_room, [[19.0, 2.5]]])  # the robot entered at the east end
    ROOMS["LR"] = long_room
    s_doors = _corridor_scores("at_end_of", ["LR"], [H], doors=True)["LR"]
    s_centroid = _corridor_scores("at_end_of", ["LR"], [H], doors=False)["LR"]
    assert s_doors > 0.7 and s_doors > 2 * s_centroid
