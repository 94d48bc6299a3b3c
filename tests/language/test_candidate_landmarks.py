"""``language.candidate_landmarks``: a room seen through its door, never entered, is a landmark of allocentric
narration, so a clause about a room beside it is not measured from a look-alike room the robot did enter.

The layout is drawn as an occupancy grid and scanned with the simulator's ray caster from the nodes' poses (the
layout and scans of ``test_candidate_regions``), so the room seen through its door comes from real scans.
"""

from __future__ import annotations

import math

import numpy as np

from mapping.language.grounding import CANDIDATE_LANDMARK
from tests.language import test_candidate_regions as scans

#: x0, x1, y0, y1 of each room off a corridor y ∈ [0, 2], x ∈ [0, 30], with the x span of its door.
SEEN = (8.0, 13.0, 2.15, 7.0)  # north, door at x 10-11: looked into from the corridor, never entered
STUDY = (8.0, 13.0, -5.0, -0.15)  # south, across from SEEN, door at x 10-11: entered
LOOKALIKE = (22.0, 27.0, -5.0, -0.15)  # south, door at x 24-25: entered and named "lab"
BESIDE = (22.0, 27.0, 2.15, 7.0)  # north, across from LOOKALIKE, door at x 24-25: entered
DOORS = {SEEN: (10.0, 11.0), STUDY: (10.0, 11.0), LOOKALIKE: (24.0, 25.0), BESIDE: (24.0, 25.0)}
LANG = {"abstain_below": 0.0, "landmark_proximity": 10.0, "referent_salience": 10.0}


def layout() -> np.ndarray:
    """Occupied cells (row = y, col = x, origin at (−1, −6) m)."""
    res = scans.RES
    occ = np.ones((int(16 / res), int(34 / res)), bool)

    def carve(x0: float, x1: float, y0: float, y1: float) -> None:
        occ[int(round((y0 + 6) / res)):int(round((y1 + 6) / res)), int(round((x0 + 1) / res)):int(round((x1 + 1) / res))] = False

    carve(0.0, 30.0, 0.0, 2.0)
    for box, (d0, d1) in DOORS.items():
        carve(*box)
        carve(d0, d1, *((2.0, 2.15) if box[2] > 0 else (-0.15, 0.0)))
    return occ


class Tour(scans.Tour):
    def __init__(self) -> None:
        super().__init__()
        self.occ = layout()


def into(x: float, north: bool) -> list[tuple[float, float, float]]:
    s = 1.0 if north else -1.0
    return [(x, 1.0 + s * (1.7 + k), s * math.pi / 2) for k in range(4)]


def tour() -> tuple[Tour, dict[str, int]]:
    """East along the corridor past SEEN (looked into) to the far pair, into LOOKALIKE and BESIDE, back west and
    into STUDY, where the words are said."""
    t = Tour()
    ids = {"hall": t.drive([(float(x), 1.0, 0.0) for x in range(1, 29)], scans.HALL),
           "lookalike": t.drive(into(24.5, north=False), scans.ROOM), "beside": t.drive(into(24.5, north=True), scans.ROOM),
           "hall2": t.drive([(float(x), 1.0, math.pi) for x in range(23, 10, -1)], scans.HALL),
           "study": t.drive(into(10.5, north=False), scans.ROOM)}
    return t, ids


def grounded(on: bool) -> tuple[Tour, dict[str, int], dict[int, float]]:
    """The tour, its regions and "the study is near the lab"'s P(Φ = 1) per region, said in the study after the
    look-alike was named "lab"; ``candidate_landmarks`` ``on`` or off."""
    t, ids = tour()
    p = t.particle
    said = scans.narration(t, **LANG, candidate_landmarks=on)
    assert (said.free_space is not None) == on
    said.hear([p], "this is the lab", node=p.topology.members[ids["lookalike"]][-1])
    heard = said.hear([p], "the study is near the lab", node=p.topology.members[ids["study"]][0])
    (g,) = heard.groundings[p.id]
    if on:
        assert said.free_space is not None
        assert len([c for c in said.free_space.candidates(p.est) if scans.inside(c.centroid, SEEN)]) == 1
    return t, ids, g.regions


def test_a_landmark_seen_through_its_door_not_a_lookalike_entered_places_the_referent() -> None:
    """"The study is near the lab", said in the study, the lab being the room across the corridor that the robot
    only looked into; the robot named another room "lab" at the corridor's far end. The paper's landmark regions
    are mapped regions only, so the look-alike is the landmark the clause can find and the room beside it gets a
    "study" factor. With ``candidate_landmarks`` the room seen through its door is a landmark too (weighed as a
    place whose appearance is a room): the room beside the look-alike gets less than half its factor, the study
    more of the clause, and "study" is the study's most likely label."""
    _, ids, off = grounded(False)
    t, _, on = grounded(True)
    assert off[ids["study"]] < 0.25 and off[ids["beside"]] > 0.03
    assert on[ids["study"]] >= 0.3 > off[ids["study"]]
    assert on.get(ids["beside"], 0.0) < 0.6 * off[ids["beside"]]
    sem = t.semantics
    assert int(np.argmax(sem.label_distribution(ids["study"]))) == sem.labels.index("study")
    assert CANDIDATE_LANDMARK < 0 and not any(r < 0 for r in on)  # a landmark only: no factor, no referent
