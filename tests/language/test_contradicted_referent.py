"""``contradicted_below`` (issue 19 item 4; mapping/language/support.py): a referent candidate whose own evidence
says it cannot be the named place gets no label factor, so narration about a room not in the map does not
lower the category of the place that happens to fit the words."""

from __future__ import annotations

import numpy as np

from mapping.config import LanguageConfig
from mapping.language.grounding import ground_parse
from mapping.language.parser import parse_utterance
from mapping.language.support import contradicted, referent_posterior
from tests.language.test_grounding import HALL, ROOM, build, idx, room

STRONG_HALL = {"hallway": 0.95, "room": 0.025, "open_area": 0.025}


def _layout(beside: dict[str, float]) -> dict[str, tuple[list[tuple[float, float]], dict[str, float]]]:
    """A hall along x (the robot at node 0, facing east) and one small region on its left, of appearance ``beside``:
    a splinter of the hall when it looks like one. The office the guide means is not in the map."""
    return {"hall": ([(float(x), 0.0) for x in range(21)], HALL), "left": (room(2.0, 2.5), beside)}


def test_a_hall_splinter_gets_no_office_label_from_a_room_not_in_the_map() -> None:
    p, ids = build(_layout(STRONG_HALL))
    k = idx(p, "office")
    before = p.semantics.category_distribution(ids["left"])
    out = ground_parse(p, parse_utterance("the office is on the left"), node=0, key="u",
                       cfg=LanguageConfig(contradicted_below=0.25))
    assert out[0].regions == {} and out[0].skipped == "ambiguous"
    assert np.array_equal(p.semantics.category_distribution(ids["left"]), before)
    # The paper's grounding (the default, 0 = off) labels the splinter and lowers its hallway belief.
    p, ids = build(_layout(STRONG_HALL))
    out = ground_parse(p, parse_utterance("the office is on the left"), node=0, key="u", cfg=LanguageConfig())
    assert ids["left"] in out[0].regions
    hall = p.semantics.categories.index("hallway")
    assert p.semantics.category_distribution(ids["left"])[hall] < before[hall]
    assert p.semantics.label_distribution(ids["left"])[k] > 0


def test_a_room_that_fits_the_word_keeps_its_label() -> None:
    """The option leaves a candidate whose own belief can be an office alone (same factor as the default)."""
    p, ids = build(_layout(ROOM))
    out_on = ground_parse(p, parse_utterance("the office is on the left"), node=0, key="u",
                          cfg=LanguageConfig(contradicted_below=0.25))
    q, _ = build(_layout(ROOM))
    out_off = ground_parse(q, parse_utterance("the office is on the left"), node=0, key="u", cfg=LanguageConfig())
    assert ids["left"] in out_on[0].regions and out_on[0].regions == out_off[0].regions


def test_referent_posterior_counts_the_candidate_s_own_belief() -> None:
    """P(referent = f | ·) = π_f ℓ_f / (Σ π_g ℓ_g + π_∅ / L); only a candidate below chance and below the floor
    is contradicted, and a floor of 0 contradicts nothing."""
    prior, heard, n = np.array([0.5, 0.3]), np.array([0.01, 0.4]), 10
    post = referent_posterior(prior, heard, n)
    assert np.allclose(post, prior * heard / (0.005 + 0.12 + 0.2 / n))
    assert contradicted(prior, heard, n, 0.25).tolist() == [True, False]
    assert not contradicted(prior, heard, n, 0.0).any()
