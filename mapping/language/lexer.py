"""Normalisation and the longest-match lexer of the narration parser (relation phrases first, then closed classes)."""

from __future__ import annotations

import re
from dataclasses import dataclass

from mapping.language import lexicon as lx


@dataclass(frozen=True)
class Tok:
    kind: str  # REL, WORD, or the closed class itself (DET, COP, AND, ...)
    text: str
    entry: lx.RelationEntry | None = None


_CONTRACTIONS = [
    (r"\blet's\b", "let us"), (r"\bi'm\b", "i am"), (r"\b(we|you|they)'re\b", r"\1 are"),
    (r"\bcan't\b", "can not"), (r"\bwon't\b", "will not"), (r"n't\b", " not"), (r"'ve\b", " have"),
    (r"'ll\b", " will"), (r"'d\b", " would"), (r"\b(it|there|that|here|what|where|who|how|this)'s\b", r"\1 is"),
    (r"(\w)'s\b", r"\1 is"),
]


def normalise(text: str) -> str:
    """Lower case, folded quotes and dashes, contractions expanded ("the kitchen's" → "the kitchen is")."""
    t = text.lower().replace("\u2019", "'").replace("\u2018", "'").replace("`", "'")
    t = re.sub(r"[\u2013\u2014-]", " ", t)
    for pat, rep in _CONTRACTIONS:
        t = re.sub(pat, rep, t)
    return t


def lex(words: list[str]) -> list[Tok]:
    """Longest-match relation phrases first, then the closed classes; everything else is WORD."""
    out: list[Tok] = []
    i = 0
    while i < len(words):
        for phrase in lx.RELATION_PHRASES:
            n = len(phrase)
            if tuple(words[i:i + n]) == phrase:
                text = " ".join(phrase)
                out.append(Tok("REL", text, lx.RELATIONS[text]))
                i += n
                break
        else:
            w = words[i]
            kind = ("AND" if w in {"and", ","} else "COP" if w in lx.COPULAS else "DET" if w in lx.DETERMINERS
                    else "THIS" if w in {"this", "these"} else "NEG" if w in lx.NEGATIONS else "WORD")
            out.append(Tok(kind, w))
            i += 1
    return out
