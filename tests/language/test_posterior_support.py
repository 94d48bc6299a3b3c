"""``posterior_support`` (issue 19 item 4; mapping/language/support.py): an allocentric clause whose relation fits
several rooms alike is attached to the one the map singles out by its own belief, and to no other; off (the
default) the clause abstains because its best P(Φ = 1), own belief excluded, is below ``abstain_below``."""

from __future__ import annotations

import numpy as np

from mapping.config import LanguageConfig
from mapping.language.grounding import ground_parse
from mapping.language.parser import parse_utterance
from mapping.language.support import referent_posterior, supported
from tests.language.test_grounding import HALL, ROOM, build, room

#: A hall along x (the robot at node 10, in its middle) and five alike rooms around the robot.
LAYOUT = {"hall": ([(float(x), 0.0) for x in range(-10, 11)], HALL)} | {
    f"r{i}": (room(x, y), ROOM) for i, (x, y) in enumerate(((0.0, 2.5), (0.0, -2.5), (2.5, 2.5), (-2.5, 2.5),
                                                            (2.5, -2.5)))}


def _grounded(cfg: LanguageConfig) -> tuple[dict[int, float], str | None, int]:
    p, ids = build(LAYOUT)
    # an earlier "this is the kitchen" on r1: its belief now fits the word, the other rooms' do not
    p.semantics.observe_label(p.topology.mean_node(ids["r1"], p.est), "kitchen", 0.8, key="earlier")
    out = ground_parse(p, parse_utterance("the kitchen is near us"), node=10, key="u", cfg=cfg)
    return out[0].regions, out[0].skipped, ids["r1"]


def test_the_room_the_map_singles_out_gets_the_label_and_no_other() -> None:
    regions, skipped, r1 = _grounded(LanguageConfig(posterior_support=True))
    assert skipped is None and list(regions) == [r1] and 0.2 < regions[r1] < 0.8
    # The default abstains: "near us" fits five rooms alike, so every P(Φ=1) is below the floor.
    regions, skipped, _ = _grounded(LanguageConfig())
    assert regions == {} and skipped == "ambiguous"


def test_supported_is_the_referent_posterior_at_the_floor() -> None:
    prior, heard, n = np.array([0.2, 0.2, 0.2]), np.array([0.5, 0.05, 0.05]), 10
    post = referent_posterior(prior, heard, n)
    assert post[0] > 0.25 > post[1]
    assert supported(prior, heard, n, 0.25).tolist() == [True, False, False]
