"""benchmarks.language.dense_diagnostics.attribute: every node gets one cause, in the documented order, and the
costs account for the whole semantic loss the evaluation's own metric gives (1 − semantic accuracy)."""

from __future__ import annotations

import math

import pytest

from benchmarks.language.dense_diagnostics import CAUSES, attribute
from mapping.evaluation.semantic_metrics import semantic_accuracy

# Rooms: A office (nodes 0-3), B lounge (4-5), H hallway (6-8), D office (9-10), E lab (11-12), F office (13).
ROOM_OF = {0: "A", 1: "A", 2: "A", 3: "A", 4: "B", 5: "B", 6: "H", 7: "H", 8: "H", 9: "D", 10: "D",
           11: "E", 12: "E", 13: "F"}
CATEGORY = {"A": "office", "B": "lounge", "H": "hallway", "D": "office", "E": "lab", "F": "office"}
# Region 1 holds A and B (mostly A), region 2 the hallway, region 3 D, region 4 E, region 5 F.
REGION_OF = {0: 1, 1: 1, 2: 1, 3: 1, 4: 1, 5: 1, 6: 2, 7: 2, 8: 2, 9: 3, 10: 3, 11: 4, 12: 4, 13: 5}
BELIEFS = {
    1: {"office": 0.7, "lounge": 0.2, "hallway": 0.1},  # right for A (soft), B is the minority: mixed_region
    2: {"office": 0.6, "hallway": 0.4},  # the hallway believed an office
    3: {"lab": 0.6, "office": 0.4},  # D: named, an office label on it, still lab: outvoted by appearance
    4: {"office": 0.5, "lab": 0.3, "lounge": 0.2},  # E: named, no lab label on it: mass elsewhere
    5: {"lab": 0.9, "office": 0.1},  # F: never named
}
LABELS = {2: {"office": 0.8}, 3: {"office": 0.8}, 4: {"office": 0.8}}


def test_every_node_gets_its_cause_and_the_costs_sum_to_the_metric_loss() -> None:
    cause, cost = attribute(room_of=ROOM_OF, room_category=CATEGORY, region_of=REGION_OF, beliefs=BELIEFS,
                            named={"A", "B", "D", "E"}, labels_on_region=LABELS)
    assert set(cause.values()) <= set(CAUSES)
    assert [cause[n] for n in range(4)] == ["soft"] * 4
    assert cause[4] == cause[5] == "mixed_region"
    assert cause[6] == "hallway"
    assert cause[9] == "outvoted_by_appearance"
    assert cause[11] == "mass_elsewhere"
    assert cause[13] == "never_named"
    nodes = sorted(ROOM_OF)
    acc = semantic_accuracy([ROOM_OF[n] for n in nodes], [CATEGORY[ROOM_OF[n]] for n in nodes],
                            [BELIEFS[REGION_OF[n]] for n in nodes])
    assert math.fsum(cost.values()) == pytest.approx(1.0 - sum(acc.values()) / len(acc), abs=1e-12)


def test_other_categories_labels_outweighing_the_rooms_own_are_named() -> None:
    labels = {3: {"office": 0.3, "lab": 0.8}}
    cause, _ = attribute(room_of=ROOM_OF, room_category=CATEGORY, region_of=REGION_OF, beliefs=BELIEFS,
                         named={"D"}, labels_on_region=labels)
    assert cause[9] == cause[10] == "outvoted_by_labels"


def test_named_rooms_whose_utterances_left_no_factor_or_another_category_are_told_apart() -> None:
    # E (lab) is named: its utterances left no factor (abstained), or only factors of an office word (misworded).
    for words, want in (({"E": set()}, "abstained"), ({"E": {"office"}}, "misworded"), ({"E": {"lab"}}, "mass_elsewhere")):
        cause, _ = attribute(room_of=ROOM_OF, room_category=CATEGORY, region_of=REGION_OF, beliefs=BELIEFS,
                             named={"E"}, labels_on_region=LABELS, named_words=words)
        assert cause[11] == cause[12] == want


def test_the_perfect_segmentation_bracket_equals_a_layer_built_on_the_true_rooms() -> None:
    from benchmarks.language.dense_diagnostics import perfect_segmentation_beliefs, room_mean_accuracy
    from tests.semantics.layer_helpers import mapper_layer

    room = {"room": 0.9, "hallway": 0.05, "open_area": 0.05}
    hall = {"room": 0.05, "hallway": 0.9, "open_area": 0.05}
    truth = {0: "A", 1: "A", 2: "A", 3: "H", 4: "H", 5: "H"}
    looks = {0: room, 1: room, 2: room, 3: hall, 4: hall, 5: hall}

    def layer(region_of: dict[int, int]):  # type: ignore[no-untyped-def]
        sem = mapper_layer()
        for n, r in region_of.items():
            sem.add_node(n, r)
            sem.observe_appearance(n, "laser", looks[n])
        sem.observe_label(1, "office", 0.8, key="utterance:0")
        return sem

    # The map joined the office with two hallway nodes (region 7) and kept one hallway node apart (region 9).
    merged = layer({0: 7, 1: 7, 2: 7, 3: 7, 4: 7, 5: 9})
    got = perfect_segmentation_beliefs(merged, truth)
    ref = layer({0: 1, 1: 1, 2: 1, 3: 2, 4: 2, 5: 2})
    for g, r in (("A", 1), ("H", 2)):
        want = dict(zip(ref.categories, ref.category_distribution(r).tolist(), strict=True))
        assert got[g] == pytest.approx(want, abs=1e-9)
    assert merged.region_of(3) == 7  # the map's own layer is left as it was
    cats = {"A": "office", "H": "hallway"}
    perfect = room_mean_accuracy(truth, cats, {n: got[g] for n, g in truth.items()}, hard=True)
    assert perfect == 1.0


def test_the_room_view_gives_every_rooms_loss_to_one_bucket() -> None:
    from benchmarks.language.dense_diagnostics import room_view

    said = {"factors": [{"rho": 0.8}]}
    row = {"rooms": 4, "rooms_detail": [
        {"category": "hallway", "accuracy": 0.9, "utterances": [], "causes": {"soft": 3}},
        {"category": "office", "accuracy": 0.5, "utterances": [], "causes": {"soft": 2}},
        {"category": "lab", "accuracy": 0.2, "utterances": [{"factors": []}], "causes": {"abstained": 5}},
        {"category": "lounge", "accuracy": 0.6, "utterances": [said], "causes": {"mixed_region": 1, "soft": 3}}]}
    v = room_view(row)
    assert v == pytest.approx({"hallways": 0.025, "never_named": 0.125, "abstained_only": 0.2,
                               "named_other_region": 0.025, "named_rest": 0.075})
    assert sum(v.values()) == pytest.approx(1 - (0.9 + 0.5 + 0.2 + 0.6) / 4)
