"""Narration: parse typed utterances and ground them into the semantic graph (ICRA 2014 §IV-C.2, §V-E)."""

from __future__ import annotations

from mapping.language.lexicon import CANONICAL_RELATIONS
from mapping.language.parser import Clause, UtteranceParse, parse_utterance

__all__ = ["CANONICAL_RELATIONS", "Clause", "UtteranceParse", "parse_utterance"]
