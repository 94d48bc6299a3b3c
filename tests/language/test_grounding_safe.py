"""Narration that never makes the map worse (issue 19): groundings the map cannot support abstain or are bounded."""

from __future__ import annotations

import numpy as np

from mapping.config import LanguageConfig
from mapping.language.grounding import ground_parse
from mapping.language.parser import parse_utterance
from tests.language.test_grounding import HALL, LAYOUT, ROOM, build, idx, room

#: A hall with three rooms on each side, none labelled: "the office" fits every room equally (appearance cannot
#: tell an office from another room), so "across from the office" fits all six.
SIX_ROOMS = {"hall": ([(float(x), 0.0) for x in range(21)], HALL),
             **{f"n{x}": (room(float(x), 3.5), ROOM) for x in (3, 9, 15)},
             **{f"s{x}": (room(float(x), -3.5), ROOM) for x in (3, 9, 15)}}


def test_an_ambiguous_allocentric_utterance_pushes_no_wrong_room() -> None:
    """The kitchen is the room past the hall's end, not mapped yet; the description fits the six mapped rooms alike.
    The paper's grounding (``abstain_below = 0``) spreads the clause over them and raises P(kitchen) in five of
    them by half or more, all wrong; the default abstains: no marginal moves."""
    p, ids = build(SIX_ROOMS)
    k = idx(p, "kitchen")
    before = {n: p.semantics.label_distribution(r) for n, r in ids.items()}
    out = ground_parse(p, parse_utterance("the kitchen is across from the office"), node=9, key="u", cfg=LanguageConfig())
    for n, r in ids.items():
        assert np.array_equal(p.semantics.label_distribution(r), before[n]), n
    assert out[0].skipped == "ambiguous" and out[0].regions == {}
    # What the paper's grounding did: five rooms moved towards "kitchen" by 50 % or more.
    p, ids = build(SIX_ROOMS)
    ground_parse(p, parse_utterance("the kitchen is across from the office"), node=9, key="u",
                 cfg=LanguageConfig(abstain_below=0.0))
    raised = [n for n, r in ids.items() if n != "hall" and p.semantics.label_distribution(r)[k] > 1.5 * before[n][k]]
    assert len(raised) >= 5


def test_a_description_that_singles_out_one_or_two_rooms_still_labels_them() -> None:
    """Abstention leaves a clear description alone (the Fig. 8 case: two rooms down the hall, then one)."""
    p, ids = build(LAYOUT)
    out = ground_parse(p, parse_utterance("the lounge is down the hall"), node=0, key="u", cfg=LanguageConfig())
    assert out[0].skipped is None and set(out[0].regions) == {ids["far_room"], ids["south_room"]}



def test_an_abstained_clause_that_singles_one_room_out_keeps_it_with_abstain_keep_lead() -> None:
    """"The study is next to the hallway" said at the hall's west end: the room beside the robot leads (ρ 0.13,
    2.5 times any other room) but stays below the abstention's floor. By default the clause abstains and that room's
    label distribution ties office and study (ψ gives both words of the category the same P(Λ | C)), so the heard
    word is not first; with ``abstain_keep_lead`` 2 that room alone takes the factor, its ρ unchanged, and "study"
    is first there; at a lead of 3 the clause abstains again."""
    text = "the study is next to the hallway"
    p, ids = build(SIX_ROOMS)
    s, o = idx(p, "study"), idx(p, "office")
    before = {n: p.semantics.label_distribution(r) for n, r in ids.items()}
    assert before["n3"][s] == before["n3"][o]  # the tie
    out = ground_parse(p, parse_utterance(text), node=0, key="u", cfg=LanguageConfig())
    assert out[0].skipped == "ambiguous" and int(np.argmax(p.semantics.label_distribution(ids["n3"]))) != s
    p, ids = build(SIX_ROOMS)
    out = ground_parse(p, parse_utterance(text), node=0, key="u", cfg=LanguageConfig(abstain_keep_lead=2.0))
    assert out[0].skipped is None and set(out[0].regions) == {ids["n3"]} and 0.1 < out[0].regions[ids["n3"]] < 0.25
    assert int(np.argmax(p.semantics.label_distribution(ids["n3"]))) == s
    for n, r in ids.items():
        if n != "n3":
            assert np.array_equal(p.semantics.label_distribution(r), before[n]), n
    p, ids = build(SIX_ROOMS)
    out = ground_parse(p, parse_utterance(text), node=0, key="u", cfg=LanguageConfig(abstain_keep_lead=3.0))
    assert out[0].skipped == "ambiguous"
