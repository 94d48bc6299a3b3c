"""merge.label_overlap (issue 19 item 4): a merge that would carry a heard label onto a region whose own category
belief disagrees is refused; regions without a heard label, or that agree, merge as in the paper."""

from __future__ import annotations

from mapping.config import SemmapConfig
from mapping.filter.label_merge import belief_overlap, label_conflict

from layer_helpers import mapper_layer

ROOM = {"room": 1.0, "hallway": 0.0, "open_area": 0.0}
HALL = {"room": 0.0, "hallway": 1.0, "open_area": 0.0}


def _layer():  # type: ignore[no-untyped-def]
    layer = mapper_layer()
    for n in range(16):  # R0: a room heard as "the office"; R1: corridor-looking; R2: room-looking, no label
        layer.observe_builtin(n, "laser", HALL if 6 <= n < 12 else ROOM)
        layer.add_node(n, 0 if n < 6 else 1 if n < 12 else 2)
    layer.observe_label(2, "office", 0.8, key="utterance:0")
    return layer


def test_a_heard_label_does_not_merge_onto_a_region_the_appearance_calls_otherwise() -> None:
    layer = _layer()
    assert layer.label_span(0) > 2.0 and layer.label_span(1) == 0.0  # one heard label ≈ 16×
    assert belief_overlap(layer, 0, 1) < 0.5 < belief_overlap(layer, 0, 2)
    assert label_conflict(layer, 0, 1, min_overlap=0.7) and label_conflict(layer, 1, 0, min_overlap=0.7)
    assert not label_conflict(layer, 0, 2, min_overlap=0.7)  # a room-looking neighbour agrees
    assert not label_conflict(layer, 1, 2, min_overlap=0.99)  # no heard label: the paper's merge
    assert SemmapConfig().merge.label_overlap is None  # off by default
