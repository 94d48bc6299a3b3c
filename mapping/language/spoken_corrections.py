"""Corrections said in words (issue 20 item 4): "no, this is the lab" and "this is not the kitchen".

The parser (:mod:`mapping.language.parser`) rejects negated descriptions: a negation is not a spatial description
the grounding can use. These two forms are not descriptions but corrections of the map where the robot is, and
become corrections (:mod:`mapping.corrections`) of the robot's region: a **rename** when the sentence says what the
place is after taking something back ("no, this is the lab", "this is the lab, not the kitchen", "this is not the
kitchen, it is the lab"), a **not_label** when it only says what the place is not ("this is not the kitchen",
"that isn't a kitchen"). Anything else is left to the parser.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from mapping.language.lexer import normalise

_DET = r"(?:(?:the|a|an|our|my)\s+)?"
_HERE = r"(?:this|it|that|here|this\s+place|this\s+room)\s+(?:is|was)\s+|we\s+are\s+in\s+|i\s+am\s+in\s+"
_WORD = r"(?P<{name}>[a-z][a-z ]*?)"
_LEAD = r"^(?:(?:ok|okay|oh|well|um|uh|actually|sorry)[\s,]+)*"
_NO = r"(?:no|nope|wrong|not\s+quite|actually)[\s,]+"
_END = r"\s*[.!]*$"

_FORMS: list[tuple[Literal["rename", "not_label"], re.Pattern[str]]] = [
    # "this is not the kitchen, it is the lab" / "no, this is not the kitchen, it is the lab"
    ("rename", re.compile(_LEAD + rf"(?:{_NO})?(?:{_HERE})not\s+{_DET}{_WORD.format(name='wrong')}\s*,?\s*"
                          rf"(?:but\s+)?(?:{_HERE}){_DET}{_WORD.format(name='label')}{_END}")),
    # "this is the lab, not the kitchen"
    ("rename", re.compile(_LEAD + rf"(?:{_NO})?(?:{_HERE}){_DET}{_WORD.format(name='label')}\s*,?\s*"
                          rf"(?:and\s+)?not\s+{_DET}{_WORD.format(name='wrong')}{_END}")),
    # "no, this is the lab"
    ("rename", re.compile(_LEAD + rf"{_NO}(?:{_HERE}){_DET}{_WORD.format(name='label')}{_END}")),
    # "this is not the kitchen", "that is no kitchen"
    ("not_label", re.compile(_LEAD + rf"(?:{_NO})?(?:{_HERE})(?:not\s+{_DET}|no\s+){_WORD.format(name='label')}{_END}")),
]


@dataclass(frozen=True)
class SpokenCorrection:
    """A correction of the robot's region: its ``label`` (rename) or the label it is not (not_label); ``wrong`` the
    label a rename takes back, when the sentence names it."""

    kind: Literal["rename", "not_label"]
    label: str
    wrong: str | None = None


def spoken_correction(text: str) -> SpokenCorrection | None:
    """The correction ``text`` says about the robot's region, or None (then it is an utterance like any other)."""
    norm = " ".join(normalise(text).replace(",", " , ").split()).replace(" ,", ",")
    for kind, pattern in _FORMS:
        m = pattern.match(norm)
        if m is None:
            continue
        label = m.group("label").strip()
        wrong = m.groupdict().get("wrong")
        if not label or label in {"not", "no"} or label.startswith(("not ", "no ")):
            continue
        return SpokenCorrection(kind=kind, label=label, wrong=wrong.strip() if wrong else None)
    return None
