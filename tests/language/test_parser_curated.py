"""Curated utterances with their expected parses (issue 5: ≥ 60 varied utterances, exact parses asserted)."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from mapping.cli import app
from mapping.language import CANONICAL_RELATIONS, parse_utterance
from mapping.simulation.narration import ALLOCENTRIC, EGOCENTRIC, EGOCENTRIC_ROOM_ONLY
from mapping.semantic_layer import default_vocabulary

R = "robot"
# (text, kind or rejection reason, clauses as (figures, relation, landmarks); egocentric clauses have relation None)
CASES: list[tuple[str, str, list[tuple[list[str], str | None, list[str]]]]] = [
    # egocentric
    ("this is the kitchen", "egocentric", [(["kitchen"], None, [])]),
    ("This is the Kitchen.", "egocentric", [(["kitchen"], None, [])]),
    ("we are in the lounge", "egocentric", [(["lounge"], None, [])]),
    ("we're in the lounge now", "egocentric", [(["lounge"], None, [])]),
    ("I'm at the elevator lobby", "egocentric", [(["elevator lobby"], None, [])]),
    ("I am at the elevator lobby", "egocentric", [(["elevator lobby"], None, [])]),
    ("here is the conference room", "egocentric", [(["conference room"], None, [])]),
    ("welcome to the lab", "egocentric", [(["lab"], None, [])]),
    ("you are now in the break room", "egocentric", [(["break room"], None, [])]),
    ("we are standing in the coffee room", "egocentric", [(["coffee room"], None, [])]),
    ("this room is the office", "egocentric", [(["office"], None, [])]),
    ("this place is the gym", "egocentric", [(["gym"], None, [])]),
    ("the kitchen is here", "egocentric", [(["kitchen"], None, [])]),
    ("the kitchen is right here", "egocentric", [(["kitchen"], None, [])]),
    ("we are entering the meeting room", "egocentric", [(["meeting room"], None, [])]),
    ("now entering the workshop", "egocentric", [(["workshop"], None, [])]),
    ("we have arrived at the cafeteria", "egocentric", [(["cafeteria"], None, [])]),
    ("we've reached the lobby", "egocentric", [(["lobby"], None, [])]),
    ("ok, this is my office", "egocentric", [(["office"], None, [])]),
    ("this is the kitchen and the lounge is next to it", "egocentric",
     [(["kitchen"], None, []), (["lounge"], "next_to", ["kitchen"])]),
    ("This is the lab. The kitchen is across from it.", "egocentric",
     [(["lab"], None, []), (["kitchen"], "across_from", ["lab"])]),
    # allocentric: one clause
    ("the kitchen is down the hallway", "allocentric", [(["kitchen"], "down", ["hallway"])]),
    ("the kitchen's down the hall", "allocentric", [(["kitchen"], "down", ["hall"])]),
    ("the exit is next to the cafeteria", "allocentric", [(["exit"], "next_to", ["cafeteria"])]),
    ("the lounge is behind us", "allocentric", [(["lounge"], "behind", [R])]),
    ("the lounge is behind you", "allocentric", [(["lounge"], "behind", [R])]),
    ("the gym is across from the office", "allocentric", [(["gym"], "across_from", ["office"])]),
    ("the gym is opposite the office", "allocentric", [(["gym"], "across_from", ["office"])]),
    ("the lab is between the kitchen and the lobby", "allocentric", [(["lab"], "between", ["kitchen", "lobby"])]),
    ("the study is near the lab", "allocentric", [(["study"], "near", ["lab"])]),
    ("the study is close to the lab", "allocentric", [(["study"], "near", ["lab"])]),
    ("the kitchen is not far from the lounge", "allocentric", [(["kitchen"], "near", ["lounge"])]),
    ("the garage is far from the kitchen", "allocentric", [(["garage"], "far_from", ["kitchen"])]),
    ("the office is beside the lab", "allocentric", [(["office"], "next_to", ["lab"])]),
    ("the office is adjacent to the lab", "allocentric", [(["office"], "next_to", ["lab"])]),
    ("the printer room is in front of us", "allocentric", [(["printer room"], "in_front_of", [R])]),
    ("the lounge is ahead of us", "allocentric", [(["lounge"], "in_front_of", [R])]),
    ("the lounge is straight ahead", "allocentric", [(["lounge"], "in_front_of", [R])]),
    ("the workshop is on the left", "allocentric", [(["workshop"], "left_of", [R])]),
    ("the workshop is to our left", "allocentric", [(["workshop"], "left_of", [R])]),
    ("the workshop is on your right", "allocentric", [(["workshop"], "right_of", [R])]),
    ("the workshop is on the right hand side", "allocentric", [(["workshop"], "right_of", [R])]),
    ("the bathroom is to the left of the kitchen", "allocentric", [(["bathroom"], "left_of", ["kitchen"])]),
    ("the bathroom is right of the kitchen", "allocentric", [(["bathroom"], "right_of", ["kitchen"])]),
    ("the lab is at the end of the corridor", "allocentric", [(["lab"], "at_end_of", ["corridor"])]),
    ("the lab is at the far end of the hall", "allocentric", [(["lab"], "at_end_of", ["hall"])]),
    ("the lab is just past the office", "allocentric", [(["lab"], "past", ["office"])]),
    ("the lab is beyond the kitchen", "allocentric", [(["lab"], "past", ["kitchen"])]),
    ("the lounge is through the lab", "allocentric", [(["lounge"], "through", ["lab"])]),
    ("the stairs are across the hall", "allocentric", [(["stairs"], "across", ["hall"])]),
    ("the library is around the corner", "allocentric", [(["library"], "around", ["corner"])]),
    ("the server room is inside the lab", "allocentric", [(["server room"], "in", ["lab"])]),
    ("the kitchen is further down the corridor", "allocentric", [(["kitchen"], "down", ["corridor"])]),
    ("the kitchen is the room at the end of the hall", "allocentric", [(["kitchen"], "at_end_of", ["hall"])]),
    ("there is a kitchen down the hall", "allocentric", [(["kitchen"], "down", ["hall"])]),
    ("there's a bathroom next to the lobby", "allocentric", [(["bathroom"], "next_to", ["lobby"])]),
    ("down the hall is the kitchen", "allocentric", [(["kitchen"], "down", ["hall"])]),
    ("to the left is the lounge", "allocentric", [(["lounge"], "left_of", [R])]),
    ("we are next to the kitchen", "allocentric", [([R], "next_to", ["kitchen"])]),
    ("this room is across from the gym", "allocentric", [([R], "across_from", ["gym"])]),
    ("you will see the kitchen on your left", "allocentric", [(["kitchen"], "left_of", [R])]),
    ("the lobby is down this hallway", "allocentric", [(["lobby"], "down", ["hallway"])]),
    ("the elevators are right behind the lounge", "allocentric", [(["elevators"], "behind", ["lounge"])]),
    ("the copy room is located near the elevator lobby", "allocentric", [(["copy room"], "near", ["elevator lobby"])]),
    # allocentric: several clauses, several figures
    ("the kitchen is down the hall past the lounge", "allocentric",
     [(["kitchen"], "down", ["hall"]), (["kitchen"], "past", ["lounge"])]),
    ("the lounge is down the hall on the left", "allocentric",
     [(["lounge"], "down", ["hall"]), (["lounge"], "left_of", [R])]),
    ("the lab is down the corridor and to the right", "allocentric",
     [(["lab"], "down", ["corridor"]), (["lab"], "right_of", [R])]),
    ("the kitchen and the lounge are next to the lobby", "allocentric",
     [(["kitchen", "lounge"], "next_to", ["lobby"])]),
    ("the kitchen, the lab and the office are down the hall", "allocentric",
     [(["kitchen", "lab", "office"], "down", ["hall"])]),
    ("the gym is across from the office and the lab is next to the gym", "allocentric",
     [(["gym"], "across_from", ["office"]), (["lab"], "next_to", ["gym"])]),
    # rejections
    ("is this the kitchen?", "question", []),
    ("where is the kitchen", "question", []),
    ("is the kitchen down the hall", "question", []),
    ("the kitchen is down the hall?", "question", []),
    ("go to the kitchen", "command", []),
    ("please turn left", "command", []),
    ("let's go to the lounge", "command", []),
    ("follow me", "command", []),
    ("the kitchen is not down the hall", "negation", []),
    ("this isn't the kitchen", "negation", []),
    ("there is no kitchen here", "negation", []),
    ("the gym is upstairs", "unknown_relation", []),
    ("the kitchen is on the second floor", "unknown_relation", []),
    ("the lab is above the lobby", "unknown_relation", []),
    ("hello robot", "no_spatial_content", []),
    ("the lounge is nice", "no_spatial_content", []),
    ("kitchen", "no_spatial_content", []),
    ("", "no_spatial_content", []),
    ("the kitchen is next to", "unparsed", []),
    ("the lab is between the kitchen", "unparsed", []),
]


def _clauses(text: str) -> list[tuple[list[str], str | None, list[str]]]:
    return [(c.figures, c.relation, c.landmarks) for c in parse_utterance(text).clauses]


def test_curated_set_is_large_and_varied() -> None:
    assert len(CASES) >= 60
    relations = {rel for _, _, cl in CASES for _, rel, _ in cl if rel}
    assert relations == set(CANONICAL_RELATIONS)
    reasons = {k for _, k, _ in CASES if k not in ("egocentric", "allocentric")}
    assert reasons == {"question", "command", "negation", "no_spatial_content", "unknown_relation", "unparsed"}


@pytest.mark.parametrize(("text", "expected", "clauses"), CASES, ids=[c[0] or "<empty>" for c in CASES])
def test_curated_parse(text: str, expected: str, clauses: list) -> None:
    got = parse_utterance(text)
    if expected in ("egocentric", "allocentric"):
        assert got.kind == expected, got.detail
        assert got.reason is None
        assert _clauses(text) == clauses
        first = got.clauses[0]
        assert (got.figure, got.relation, got.landmark) == (first.figure, first.relation, first.landmark)
        for c in got.clauses:
            assert c.figure == c.figures[0]
            assert c.landmark == (c.landmarks[0] if c.landmarks else None)
            assert c.relation is None or c.relation in CANONICAL_RELATIONS
    else:
        assert got.kind == "rejected"
        assert got.reason == expected, got.detail
        assert got.figure is None and got.relation is None
        assert got.detail


def test_simulator_phrasings_parse_exactly() -> None:
    """Every template of the simulated guide, with every vocabulary label, parses to its truth."""
    _, labels = default_vocabulary()
    for lab in labels:
        for form in EGOCENTRIC + EGOCENTRIC_ROOM_ONLY:
            assert _clauses(form.format(r=lab)) == [([lab], None, [])], form
    for rel, forms in ALLOCENTRIC.items():
        for form in forms:
            for r, l_, m in [(labels[i], labels[i - 1], labels[i - 2]) for i in range(len(labels))]:
                lms = [l_, m] if rel == "between" else [l_] if "{l}" in form else [R]
                assert _clauses(form.format(r=r, l=l_, m=m)) == [([r], rel, lms)], form.format(r=r, l=l_, m=m)


def test_command_keeps_its_clauses_but_is_rejected() -> None:
    got = parse_utterance("walk past the table next to the sink and stop at the door")
    assert got.reason == "command"
    assert _clauses("walk past the table next to the sink and stop at the door") == [
        ([R], "past", ["table"]), (["table"], "next_to", ["sink"]), ([R], "near", ["door"])]


def test_cli_json_document_is_the_model_dump() -> None:
    runner = CliRunner()
    res = runner.invoke(app, ["parse", "the lab is between the kitchen and the lobby", "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.output)
    assert set(doc) == {"kind", "clauses", "figure", "relation", "landmark", "reason"}
    assert doc == parse_utterance("the lab is between the kitchen and the lobby").model_dump()
    assert doc["clauses"][0]["landmarks"] == ["kitchen", "lobby"]
    res = runner.invoke(app, ["parse", "where is the lab?", "--json"])
    assert json.loads(res.output)["reason"] == "question"
    res = runner.invoke(app, ["parse", "the gym is upstairs"])
    assert res.exit_code == 0 and "unknown_relation" in res.output
