"""benchmarks.language.sparse_diagnostics: the ceiling is tour_gain's mean over categories with the named rooms right."""

from __future__ import annotations

import pytest

from benchmarks.language.sparse_diagnostics import ceiling_gain


def test_ceiling_makes_named_rooms_right_and_averages_over_categories() -> None:
    rooms = [{"room": "R1", "category": "office", "without": 0.5}, {"room": "R2", "category": "office", "without": 0.5},
             {"room": "R3", "category": "lounge", "without": 0.2}, {"room": "R4", "category": "hallway", "without": 0.9}]
    # office: (0.5 + 0) / 2 = 0.25; lounge 0.8; hallway 0 -> mean 0.35
    assert ceiling_gain(rooms, {"R1", "R3"}) == pytest.approx(35.0)
    assert ceiling_gain(rooms, set()) == 0.0
