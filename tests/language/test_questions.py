"""mapping.language.questions: the two questions the map answers are recognised, with the label asked about;
statements, commands and other questions are not."""

from __future__ import annotations

import pytest

from mapping.language import parse_utterance
from mapping.language.questions import Question, parse_question


@pytest.mark.parametrize(("text", "label"), [
    ("Where is the kitchen?", "kitchen"),
    ("where's the conference room", "conference room"),
    ("Where can I find a lab?", "lab"),
    ("ok so where is the break room please?", "break room"),
    ("Where are the offices located?", "offices"),
])  # fmt: skip
def test_where_is_names_the_label(text: str, label: str) -> None:
    assert parse_question(text) == Question(kind="where_is", label=label)
    assert parse_utterance(text).reason == "question"  # the narration parser rejects it: it describes nothing


@pytest.mark.parametrize("text", ["Which region am I in?", "where am I", "What room is this?", "where are we now?",
                                  "what is this place?"])  # fmt: skip
def test_which_region(text: str) -> None:
    assert parse_question(text) == Question(kind="which_region")


@pytest.mark.parametrize("text", ["this is the kitchen", "where is", "go to the kitchen", "is this the lab?",
                                  "how do I get to the kitchen?", "the kitchen is where?"])  # fmt: skip
def test_not_answered(text: str) -> None:
    assert parse_question(text) is None
