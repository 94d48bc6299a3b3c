"""Questions a person types to the map (issue 20): "where is the kitchen?" and "which region am I in?".

The narration parser rejects questions (they describe nothing); this module recognises the two the map answers
from all its particles (:mod:`mapping.uncertainty`) and names the label asked about. Anything else is None.
"""

from __future__ import annotations

import re
from typing import Literal

from pydantic import BaseModel

from mapping.language import lexicon as lx
from mapping.language.lexer import normalise

QuestionKind = Literal["where_is", "which_region"]

# "where am I", "which room are we in", "what region is this", "where is the robot"
_WHICH_REGION = re.compile(
    r"^(?:where (?:am i|are we|is the robot)(?: now| right now)?"
    r"|(?:which|what) (?:region|room|place|area|space)(?: am i| are we| is the robot)(?: in| at)?(?: now)?"
    r"|(?:which|what) (?:region|room|place|area|space) is this|what is this (?:region|room|place|area|space)?)$"
)
# "where is the kitchen", "where are the labs", "where can i find the lab", "where would i find a kitchen"
_WHERE_IS = re.compile(r"^where (?:is|are|was|were|(?:can|could|would|do|might) (?:i|we|one) find) (.+?)(?: located| at)?$")


class Question(BaseModel):
    """A recognised question: ``where_is`` with the ``label`` asked about, or ``which_region``."""

    kind: QuestionKind
    label: str | None = None


def parse_question(text: str) -> Question | None:
    """The question ``text`` asks, or None when it is not one of the two the map answers."""
    words = re.findall(r"[a-z0-9]+", normalise(text))
    while words and words[0] in lx.FILLERS:
        words = words[1:]
    while words and words[-1] in {"please", "now"}:
        words.pop()
    phrase = " ".join(words)
    if _WHICH_REGION.match(phrase):
        return Question(kind="which_region")
    m = _WHERE_IS.match(phrase)
    if m is None:
        return None
    label = [w for w in m.group(1).split() if w not in lx.DETERMINERS]
    return Question(kind="where_is", label=" ".join(label)) if label else None
