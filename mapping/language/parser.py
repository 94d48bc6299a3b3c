"""Narration parser: one typed utterance → egocentric label, spatial description clauses, or a typed rejection.

§IV-C.2 of Hemachandra et al. (ICRA 2014) distinguishes egocentric descriptions ("I am at the
living room": the label belongs to the current region) from allocentric ones ("the kitchen is down
the hallway": figure, relation, landmark), which G³ (Tellex et al. 2011) represents as spatial
description clauses (SDCs). The paper gives no parser (its utterances were typed from a fixed
set); this one is a longest-match lexer over :mod:`mapping.language.lexicon` plus a small
recursive-descent grammar (EBNF, ``NP`` a determiner and content words)::

    utterance := sentence (("and" | ",") sentence)*
    sentence  := "this" [GENERIC] COP NP | "here" COP NP | "welcome" "to" NP | NP COP "here"
               | SUBJ COP [EGO_VERB]* ("in" | "at" | "inside" | "entering") NP
               | SUBJ ["have"] ("arrived" | "reached" | "entered") ["at" | "in"] NP     (egocentric)
               | figures COP [DET GENERIC] chain | "there" COP figures chain
               | chain COP figures | (SUBJ | "this" [GENERIC]) COP chain
               | SUBJ ["will" | "can"] "see" figures chain                             (allocentric)
    figures   := NP (("and" | ",") NP)*
    chain     := clause ([","|"and"|"then"] clause)*
    clause    := INTENSIFIER* RELATION (NP "and" NP | NP | ROBOT | ε)

The robot as landmark ("behind us", "to our left", a projective relation with no landmark) is
``"robot"``; a clause whose figure is the current place ("we are next to the kitchen") has figure
``"robot"``. Commands are rejected (they say nothing about the map) but keep the clauses found in
their prepositional phrases, so route instructions can be scored (``benchmarks/parser_r2r.py``).
"""

from __future__ import annotations

import re
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from mapping.language import lexicon as lx
from mapping.language.lexer import Tok, lex, normalise

ROBOT = "robot"
RejectReason = Literal["question", "command", "negation", "no_spatial_content", "unknown_relation", "unparsed"]
_UNSUPPORTED_SPATIAL = lx.PREPOSITIONS | {"there", "north", "south", "east", "west", "upstairs", "downstairs",
                                          "nearer", "closer", "further", "farther", "elsewhere", "outdoors"}


class Clause(BaseModel):
    """One spatial description clause (figure, relation, landmark); an egocentric label has no relation."""

    model_config = ConfigDict(frozen=True)

    figure: str
    figures: list[str]
    relation: str | None = None
    landmark: str | None = None
    landmarks: list[str] = Field(default_factory=list)


class UtteranceParse(BaseModel):
    """The parse of one utterance; ``model_dump()`` is the ``semmap parse --json`` document (issue 5)."""

    kind: Literal["egocentric", "allocentric", "rejected"]
    clauses: list[Clause] = Field(default_factory=list)
    figure: str | None = None
    relation: str | None = None
    landmark: str | None = None
    reason: RejectReason | None = None
    #: A human sentence saying why (rejections) — not part of the JSON document.
    detail: str = Field("", exclude=True)

    @property
    def usable(self) -> bool:
        return self.kind != "rejected"


class _Fail(Exception):
    def __init__(self, reason: RejectReason, detail: str) -> None:
        super().__init__(detail)
        self.reason = reason
        self.detail = detail


class _Parser:
    """Recursive descent with backtracking over a token list (positions are plain ints)."""

    def __init__(self, toks: list[Tok], *, command: bool = False) -> None:
        self.t = toks
        self.prev_figure: str | None = None
        self.command = command  # in commands, verbs and manner adverbs end a noun phrase

    def text(self, i: int) -> str | None:
        return self.t[i].text if i < len(self.t) else None

    def kind(self, i: int) -> str | None:
        return self.t[i].kind if i < len(self.t) else None

    # -- noun phrases -------------------------------------------------------------------------
    def np(self, i: int, *, allow_pronoun: bool = False) -> tuple[str, int] | None:
        """DET? WORD+ ("of" DET? WORD+)? → (phrase without determiners, next position)."""
        j = i
        if self.kind(j) in {"DET", "THIS"}:
            j += 1
        words: list[str] = []
        while self.kind(j) == "WORD" and self._content(self.text(j)):
            w = self.t[j].text
            if self.command and self._ends_np(j, after_det=not words and j > i):
                break
            words.append(w)
            j += 1
        if not words:
            if allow_pronoun and self.text(i) in {"it", "them", "there"} and self.prev_figure:
                return self.prev_figure, i + 1
            return None
        if words in (["it"], ["them"]):
            return (self.prev_figure, j) if allow_pronoun and self.prev_figure else None
        if self.text(j) == "of" and self.kind(j + 1) in {"DET", "THIS", "WORD"}:
            tail = self.np(j + 1)
            if tail is not None:
                return " ".join(words) + " of " + tail[0], tail[1]
        return " ".join(words), j

    def _ends_np(self, j: int, *, after_det: bool) -> bool:
        """In a command, a verb taking its own phrase ("the bed walking in the room") or a manner adverb
        ("a hard left through") ends the noun phrase; "the left side", "the double open doors" do not."""
        w = self.t[j].text
        nxt = self.t[j + 1] if j + 1 < len(self.t) else None
        if w in lx.COMMAND_NP_STOP:
            return not (after_det and nxt is not None and nxt.kind == "WORD")
        if lx.is_verb_form(w):
            return not after_det  # "the opening", "the landing": a noun right after its determiner
        return False

    @staticmethod
    def _content(w: str | None) -> bool:
        return w is not None and w not in (lx.PREPOSITIONS | lx.WH_WORDS | lx.SUBJECT_PRONOUNS | {"here", "there",
                                                "now", "welcome", "then", "too", "see", "will", "can", "have"})

    def figures(self, i: int) -> tuple[list[str], int] | None:
        first = self.np(i)
        if first is None:
            return None
        names, j = [first[0]], first[1]
        while self.kind(j) == "AND":
            k = j + 1 if not (self.text(j) == "," and self.text(j + 1) == "and") else j + 2
            nxt = self.np(k)
            if nxt is None:
                break
            names.append(nxt[0])
            j = nxt[1]
        return names, j

    # -- relation chains ----------------------------------------------------------------------
    def clause(self, i: int) -> tuple[str, list[str], int] | None:
        j = i
        while self.text(j) in lx.INTENSIFIERS and self.kind(j) == "WORD":
            j += 1
        if self.kind(j) != "REL":
            return None
        tok = self.t[j]
        assert tok.entry is not None
        rel, j = tok.entry.relation, j + 1
        if tok.entry.robot:
            return rel, [ROBOT], j
        if rel == "between":
            a = self.np(j, allow_pronoun=True)
            if a and self.kind(a[1]) == "AND":
                b = self.np(a[1] + 1, allow_pronoun=True)
                if b:
                    return rel, [a[0], b[0]], b[1]
            raise _Fail("unparsed", "'between' needs two landmarks: 'between the A and the B'")
        if self.text(j) in lx.ROBOT_WORDS or self.text(j) == "here":
            nxt = self.text(j + 1)
            if self.text(j) == "you" and nxt is not None and (lx.is_verb_form(nxt) or nxt in {"are", "have", "get"}):
                return None  # temporal: "after you leave the office"
            return rel, [ROBOT], j + 1
        if self.text(j) == "the" and self.text(j + 1) == "robot":
            return rel, [ROBOT], j + 2
        lm = self.np(j, allow_pronoun=True)
        if lm is not None:
            return rel, [lm[0]], lm[1]
        if tok.entry.optional_landmark or rel in lx.PROJECTIVE:
            return rel, [ROBOT], j
        return None

    def chain(self, i: int) -> tuple[list[tuple[str, list[str]]], int] | None:
        first = self.clause(i)
        if first is None:
            return None
        out, j = [(first[0], first[1])], first[2]
        while True:
            k = j + 1 if self.kind(j) == "AND" or self.text(j) == "then" else j
            nxt = self.clause(k)
            if nxt is None:
                return out, j
            out.append((nxt[0], nxt[1]))
            j = nxt[2]

    # -- sentences ----------------------------------------------------------------------------
    def sentence(self, i: int) -> tuple[str, list[Clause], int]:
        """(kind, clauses, next position) or raise :class:`_Fail`."""
        for rule in (self._ego, self._allo):
            got = rule(i)
            if got is not None:
                kind, clauses, j = got
                if clauses:
                    self.prev_figure = clauses[-1].figure if clauses[-1].figure != ROBOT else self.prev_figure
                return kind, clauses, self._trailing(j)
        raise self._explain(i)

    def _trailing(self, j: int) -> int:
        while self.text(j) in {"now", "too", "also", "here", "again", "then", "as", "well"} and self.kind(j) == "WORD":
            j += 1
        return j

    def _ego(self, i: int) -> tuple[str, list[Clause], int] | None:
        t, j = self.text, i
        if t(j) in {"this", "these"}:
            j += 1
            if t(j) in lx.GENERIC_HEADS:
                j += 1
            if self.kind(j) == "COP" and (np := self.np(j + 1)) is not None:
                return self._ego_result([np[0]], np[1])
            return None
        if t(j) == "here" and self.kind(j + 1) == "COP" and (figs := self.figures(j + 2)):
            return self._ego_result(*figs)
        if t(j) == "welcome" and t(j + 1) == "to" and (figs := self.figures(j + 2)):
            return self._ego_result(*figs)
        if t(j) in {"now", "entering", "arriving"}:
            k = j + 1 if t(j) == "now" else j
            if t(k) in {"entering", "arriving"}:
                k += 1 + (t(k + 1) in {"at", "in"})
                if (figs := self.figures(k)):
                    return self._ego_result(*figs)
        if t(j) in lx.SUBJECT_PRONOUNS:
            k = j + 1
            if t(k) in {"am", "are", "is"}:
                k += 1
                while t(k) in {"now", "standing", "currently", "right", "just", "all", "sitting"}:
                    k += 1
                tok = self.t[k] if k < len(self.t) else None
                if tok is not None and tok.kind == "REL" and tok.text in lx.EGO_PREPS:
                    if (figs := self.figures(k + 1)):
                        return self._ego_result(*figs)
                if t(k) in {"entering", "inside", "arriving", "arrived"}:
                    k += 1 + (t(k + 1) in {"at", "in"} or (self.kind(k + 1) == "REL" and t(k + 1) in lx.EGO_PREPS))
                    if (figs := self.figures(k)):
                        return self._ego_result(*figs)
                return None
            if t(k) == "have":
                k += 1
            if t(k) in {"arrived", "reached", "entered"}:
                k += 1 + (t(k + 1) in {"at", "in"})
                if (figs := self.figures(k)):
                    return self._ego_result(*figs)
            return None
        figs = self.figures(i)
        if figs and self.kind(figs[1]) == "COP":
            k = figs[1] + 1
            while t(k) in {"right", "just", "now"}:
                k += 1
            if t(k) == "here" and k + 1 >= len(self.t) or (t(k) == "here" and self.kind(k + 1) == "AND"):
                return self._ego_result(figs[0], k + 1)
        return None

    @staticmethod
    def _ego_result(figs: list[str], j: int) -> tuple[str, list[Clause], int]:
        return "egocentric", [Clause(figure=figs[0], figures=figs)], j

    def _allo(self, i: int) -> tuple[str, list[Clause], int] | None:
        t, j = self.text, i
        figs: tuple[list[str], int] | None
        if t(j) == "there" and self.kind(j + 1) == "COP" and (figs := self.figures(j + 2)):
            if (ch := self.chain(figs[1])):
                return self._allo_result(figs[0], *ch)
        if t(j) in lx.SUBJECT_PRONOUNS:
            k = j + 1 + (t(j + 1) in {"will", "can", "should", "might", "may"})
            if t(k) == "see" and (figs := self.figures(k + 1)) and (ch := self.chain(figs[1])):
                return self._allo_result(figs[0], *ch)
            if t(j + 1) in {"am", "are", "is"} and (ch := self.chain(j + 2)):
                return self._allo_result([ROBOT], *ch)
            return None
        if t(j) in {"this", "these"}:
            k = j + 1 + (t(j + 1) in lx.GENERIC_HEADS)
            if self.kind(k) == "COP" and (ch := self.chain(k + 1)):
                return self._allo_result([ROBOT], *ch)
            return None
        ch = self.chain(j)
        if ch and self.kind(ch[1]) == "COP" and (figs := self.figures(ch[1] + 1)):
            return self._allo_result(figs[0], ch[0], figs[1])  # inverted: "down the hall is the kitchen"
        figs = self.figures(j)
        if figs and self.kind(figs[1]) == "COP":
            k = figs[1] + 1
            if self.kind(k) == "DET" and t(k + 1) in lx.GENERIC_HEADS:
                k += 2  # "the kitchen is the room at the end of the hall"
            if (ch := self.chain(k)):
                return self._allo_result(figs[0], *ch)
        return None

    @staticmethod
    def _allo_result(figs: list[str], rels: list[tuple[str, list[str]]], j: int) -> tuple[str, list[Clause], int]:
        clauses = [Clause(figure=figs[0], figures=figs, relation=r, landmark=lms[0], landmarks=lms) for r, lms in rels]
        return "allocentric", clauses, j

    def _explain(self, i: int) -> _Fail:
        """Why no rule matched: the word after the copula names an unknown relation, or nothing spatial."""
        figs = self.figures(i)
        k = figs[1] if figs else i
        if self.kind(k) == "COP":
            k += 1
            while self.text(k) in lx.INTENSIFIERS:
                k += 1
            w = self.text(k)
            if w in _UNSUPPORTED_SPATIAL:
                return _Fail("unknown_relation", f"'{w}' is not a supported relation ({', '.join(lx.CANONICAL_RELATIONS)})")
            if self.kind(k) == "REL":
                return _Fail("unparsed", f"relation '{w}' without a landmark it can take")
        if not any(tok.kind == "REL" for tok in self.t[i:]):
            return _Fail("no_spatial_content", "neither a place label ('this is the kitchen') nor a spatial relation")
        word = self.text(k) or "<end>"
        return _Fail("unparsed", f"unexpected '{word}' at word {k + 1}")

    def utterance(self) -> tuple[str, list[Clause]]:
        kind, clauses, j = self.sentence(0)
        while j < len(self.t):
            if self.kind(j) != "AND" and self.text(j) not in {"but", "while"}:
                raise _Fail("unparsed", f"unexpected '{self.text(j)}' at word {j + 1}")
            j += 1 + (self.text(j) == "," and self.text(j + 1) in {"and", "but"})
            _, more, j = self.sentence(j)
            clauses += more
        return kind, clauses


def _command_clauses(toks: list[Tok]) -> list[Clause]:
    """The SDCs of an imperative ("walk past the table next to the sink"): the addressee's path is the
    figure of each path phrase; a static relation right after a noun phrase modifies that noun."""
    p = _Parser(toks, command=True)
    out: list[Clause] = []
    last_np_end, last_np = -1, None
    i = 0
    while i < len(toks):
        if toks[i].kind == "REL" or (toks[i].text in lx.INTENSIFIERS and p.kind(i + 1) == "REL"):
            try:
                got = p.clause(i)
            except _Fail:
                got = None
            if got is not None:
                rel, lms, j = got
                attach = last_np_end == i and last_np and rel not in lx.PATH_RELATIONS
                fig = last_np if attach and last_np else ROBOT
                if fig not in lms:  # "go to your left": the robot related to itself is a turn, not a clause
                    out.append(Clause(figure=fig, figures=[fig], relation=rel, landmark=lms[0], landmarks=lms))
                last_np, last_np_end = (lms[0] if lms[0] != ROBOT else None), j
                i = j
                continue
        np_ = p.np(i) if toks[i].kind in {"DET", "THIS", "WORD"} else None
        if np_ is not None and not lx.is_verb_form(toks[i].text):
            last_np, last_np_end = np_
            i = last_np_end
            continue
        i += 1
    return out


def _has_command_clause(words: list[str]) -> bool:
    """A command verb used as a verb (not right after a determiner: "the exit", "a turn")."""
    return any(w in lx.COMMAND_VERBS and (k == 0 or words[k - 1] not in lx.DETERMINERS | {"this"})
               for k, w in enumerate(words))


def _reject(reason: RejectReason, detail: str, clauses: list[Clause] | None = None) -> UtteranceParse:
    return UtteranceParse(kind="rejected", reason=reason, detail=detail, clauses=clauses or [])


def parse_sentence(text: str, *, previous: str | None = None) -> UtteranceParse:
    """Parse one sentence (no sentence-final punctuation inside); ``previous`` is what "it" refers to."""
    norm = normalise(text)
    question = "?" in norm
    words = re.findall(r"[a-z0-9]+|,", norm)
    while words and words[0] in lx.FILLERS | {","}:
        words = words[1:]
    while words and words[-1] == ",":
        words.pop()
    if not words:
        return _reject("no_spatial_content", "empty utterance")
    toks = lex(words)
    first = words[0]
    if question or first in lx.WH_WORDS or (first in lx.AUX_FIRST and len(words) > 1 and words[1] not in {"not"}
                                             and toks[0].kind != "REL"):
        return _reject("question", "questions are not descriptions of the map")
    if any(tk.kind == "NEG" for tk in toks) and not (first in lx.DETERMINERS and len(words) <= 2):
        return _reject("negation", "negated descriptions are not grounded")
    imperative = (first in lx.COMMAND_VERBS and toks[0].kind == "WORD") or words[:2] == ["let", "us"] or (
        first == "you" and len(words) > 2 and words[1] in {"should", "need", "must", "have", "want", "will", "can"}
        and words[2] != "see")
    if imperative:
        return _reject("command", "commands say where to go, not what is where", _command_clauses(toks))
    parser = _Parser(toks)
    parser.prev_figure = previous
    try:
        kind, clauses = parser.utterance()
    except _Fail as f:
        # A route instruction with a subordinate clause first ("after you leave the office go to ..."):
        # a command verb opening any clause makes it a command.
        if f.reason in {"unparsed", "no_spatial_content"} and _has_command_clause(words):
            return _reject("command", "commands say where to go, not what is where", _command_clauses(toks))
        return _reject(f.reason, f.detail)
    top = clauses[0]
    return UtteranceParse(kind=kind, clauses=clauses, figure=top.figure, relation=top.relation,  # type: ignore[arg-type]
                          landmark=top.landmark)


def parse_utterance(text: str) -> UtteranceParse:
    """Parse one typed utterance; several sentences ("This is the lab. The kitchen is next door.") are
    parsed one by one and their clauses joined, the kind taken from the first usable sentence."""
    parts = [s for s in re.split(r"(?<=[.!;?])\s*|\n", text.strip()) if s and s.strip(" .!;")]
    parses: list[UtteranceParse] = []
    previous: str | None = None
    for s in parts:
        got = parse_sentence(s if s.strip().endswith("?") else s.strip(" .!;"), previous=previous)
        named = [c.figure for c in got.clauses if c.figure != ROBOT]
        previous = named[-1] if got.usable and named else previous
        parses.append(got)
    if not parses:
        return _reject("no_spatial_content", "empty utterance")
    usable = [p for p in parses if p.usable]
    if not usable:
        return parses[0]
    clauses = [c for p in usable for c in p.clauses]
    top = clauses[0]
    return UtteranceParse(kind=usable[0].kind, clauses=clauses, figure=top.figure, relation=top.relation,
                          landmark=top.landmark)
