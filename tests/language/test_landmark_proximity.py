"""``language.landmark_proximity``: a landmark word that names many rooms is weighed toward the ones near the robot."""

from __future__ import annotations

import numpy as np

from mapping.config import LanguageConfig
from mapping.language.grounding import ground_parse
from mapping.language.parser import parse_utterance
from tests.language.test_grounding import HALL, ROOM, build, idx, room

#: A hall with two pairs of neighbouring rooms, none labelled: one pair beside the robot (node 0, the hall's west
#: end), one 19 m down the hall. Appearance cannot tell an office from a lab, so "the office" fits all four rooms.
TWO_PAIRS = {"hall": ([(float(x), 0.0) for x in range(27)], HALL),
             "a1": (room(3.0, 3.5), ROOM), "a2": (room(5.5, 3.5), ROOM),
             "b1": (room(22.0, 3.5), ROOM), "b2": (room(24.5, 3.5), ROOM)}


def test_a_landmark_word_naming_many_rooms_is_weighed_toward_the_robot() -> None:
    """"The lab is near the office" said beside the first pair. The paper's landmark weights (the label marginal
    alone) are the same for all four rooms, so the clause labels the far pair as much as the near one (ρ 0.17
    each); with ``landmark_proximity`` 10 m the far rooms are pruned as landmarks: the far pair gets no factor and
    keeps its marginals bit for bit, and the near pair's ρ rises from 0.17 to at least 0.27."""
    text = "the lab is near the office"
    p, ids = build(TWO_PAIRS)
    out = ground_parse(p, parse_utterance(text), node=0, key="u", cfg=LanguageConfig(abstain_below=0.0))
    rho = out[0].regions
    assert all(abs(rho[ids[n]] - rho[ids["a1"]]) < 0.01 for n in ("a2", "b1", "b2"))
    p, ids = build(TWO_PAIRS)
    lab = idx(p, "lab")
    before = {n: p.semantics.label_distribution(r) for n, r in ids.items()}
    out = ground_parse(p, parse_utterance(text), node=0, key="u",
                       cfg=LanguageConfig(abstain_below=0.0, landmark_proximity=10.0))
    near = out[0].regions
    assert ids["b1"] not in near and ids["b2"] not in near
    for n in ("b1", "b2"):
        assert np.array_equal(p.semantics.label_distribution(ids[n]), before[n])
    for n in ("a1", "a2"):
        assert near[ids[n]] >= 0.27 > 0.17 >= rho[ids[n]] - 0.01
        assert p.semantics.label_distribution(ids[n])[lab] > 3 * before[n][lab]
