"""The dense-narration audit's classes (a)-(e) (benchmarks/language/dense_cause_audit.py)."""

from __future__ import annotations

import pytest

from benchmarks.language.dense_cause_audit import audit_row


def _room(room: str, category: str, loss: dict[str, float], regions: list[tuple[int, int, str]],
          utterances: list[dict[str, object]] | None = None) -> dict[str, object]:
    return {"room": room, "category": category, "nodes": sum(n for _, n, _ in regions), "accuracy": 1.0 - 4 * sum(loss.values()),
            "loss": loss, "named": bool(utterances), "utterances": utterances or [],
            "regions": [{"region": r, "nodes": n, "of": 10, "majority_room": m, "belief": {}, "labels": []}
                        for r, n, m in regions]}


def _factor(node: int, room: str, region: int) -> dict[str, object]:
    return {"node": node, "rho": 0.8, "room": room, "region": region, "region_room": None, "m_from_room": 0.0}


def test_a_label_on_its_own_room_in_a_shared_region_is_segmentation_and_one_on_another_room_is_grounding() -> None:
    # Region 1 holds the lounge L and the office O; region 2 is the corridor H. The lounge was named on its own nodes
    # (right grounding), the office's label landed on a corridor node (wrong grounding).
    rows = {"building": "b", "seed": 0, "semantic_accuracy": 0.5, "rooms": 4, "rooms_detail": [
        _room("L", "lounge", {}, [(1, 6, "L")], [{"factors": [_factor(3, "L", 1)]}]),
        _room("O", "office", {"mixed_region": 0.1}, [(1, 4, "L")], [{"factors": [_factor(20, "H", 2)]}]),
        _room("H", "hallway", {"hallway": 0.05}, [(2, 9, "H")]),
        _room("K", "kitchen", {"never_named": 0.02, "soft": 0.01}, [(3, 5, "K")]),
    ]}
    t = audit_row(rows)
    assert t["loss"]["a_unheard"] == pytest.approx(0.1)  # O's nodes are in L's region; O's own label is elsewhere
    assert t["loss"]["c"] == pytest.approx(0.05)  # the corridor holds the office's label, on a corridor node
    assert t["loss"]["b"] == pytest.approx(0.03)  # K: never named, and spread with no label on its region
    assert t["loss"]["a_heard"] == t["loss"]["d"] == t["loss"]["e"] == 0.0
