"""``egocentric_visit_m`` (issue 19 item 4; mapping/language/visit.py): "this is the kitchen" is about the robot's
visit, so when the room's nodes are split between two regions each region gets ρ times its share of the visit's
nodes; off (the default, the paper) the label goes whole to the region of the node where it was said."""

from __future__ import annotations

from mapping.config import LanguageConfig
from mapping.language.grounding import ground_parse
from mapping.language.parser import parse_utterance
from tests.language.test_grounding import HALL, ROOM, build

#: A hall (nodes 0-20), then a room walked through node by node (1 m apart) whose six nodes are in two regions.
LAYOUT = {"hall": ([(float(x), 0.0) for x in range(21)], HALL),
          "room_a": ([(20.0, float(y)) for y in (1, 2, 3)], ROOM),
          "room_b": ([(20.0, float(y)) for y in (4, 5, 6)], ROOM)}


def _regions(cfg: LanguageConfig) -> tuple[dict[int, float], dict[str, int]]:
    p, ids = build(LAYOUT)
    out = ground_parse(p, parse_utterance("this is the kitchen"), node=23, key="u", cfg=cfg)
    return out[0].regions, ids


def test_a_room_split_in_two_regions_gets_the_label_on_both() -> None:
    regions, ids = _regions(LanguageConfig(egocentric_visit_m=3.0))
    # 3 of the visit's 6 nodes each, the hall none
    assert sorted(regions) == [ids["room_a"], ids["room_b"]] and all(abs(r - 0.4) < 1e-12 for r in regions.values())
    regions, ids = _regions(LanguageConfig())
    assert regions == {ids["room_a"]: 0.8}


def test_a_visit_within_one_region_is_the_paper_s_single_factor() -> None:
    p, ids = build({"hall": LAYOUT["hall"], "room": (LAYOUT["room_a"][0] + LAYOUT["room_b"][0], ROOM)})
    out = ground_parse(p, parse_utterance("this is the kitchen"), node=23, key="u",
                       cfg=LanguageConfig(egocentric_visit_m=3.0))
    assert out[0].regions == {ids["room"]: 0.8}
    assert p.semantics.label_factors("u") == ((False, 23, "kitchen", 0.8),)
