"""benchmarks.mapping.room_diagnostics' Jaccard loss by cause, and the configuration override of
benchmarks.mapping.varied_tours' mapping runs (``--set``)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from benchmarks.mapping.room_diagnostics import jaccard_loss
from benchmarks.mapping.varied_tours import _map

sys.path.insert(0, str(Path(__file__).parent / "semantic_graph"))
from two_room_world import drive, two_rooms  # noqa: E402

TRUE = ["X"] * 4 + ["Y"] * 4


def test_jaccard_loss_adds_up_to_the_maps_loss_and_names_its_cause() -> None:
    # One region over both rooms: each room's J is 0.5, the map's loss 50 points, all of it the other room's nodes.
    assert jaccard_loss((0,) * 8, TRUE, [({0, 1, 2, 3}, {4, 5, 6, 7})]) == {"split": 0.0, "merged": 50.0, "never_cut": 0.0}
    assert jaccard_loss((0,) * 8, TRUE, []) == {"split": 0.0, "merged": 0.0, "never_cut": 50.0}
    # Room X in two regions of two nodes (J 0.5), room Y whole: 25 points, split.
    assert jaccard_loss((0, 0, 1, 1, 2, 2, 2, 2), TRUE, []) == {"split": 25.0, "merged": 0.0, "never_cut": 0.0}
    # A merge of X's own pieces brings no other room's node.
    assert jaccard_loss((0, 0, 0, 0, 2, 2, 2, 2), TRUE, [({0, 1}, {2, 3})]) == {"split": 0.0, "merged": 0.0, "never_cut": 0.0}


def test_varied_tours_maps_with_the_overrides() -> None:
    occ, _ = two_rooms()
    events, _, _ = drive(occ, [(1.5, 1.5), (4.0, 3.0)])
    mapper, _ = _map(events, 0, 2, False, {"merge.colocation": 0.5})
    assert mapper.config.merge.colocation == pytest.approx(0.5)
    assert mapper.config.particles.count == 2
    plain, _ = _map(events, 0, 2, False)
    assert plain.config.merge.colocation is None
