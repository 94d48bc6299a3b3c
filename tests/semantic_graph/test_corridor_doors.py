"""A door wider than ``doorways.width`` in a wide corridor (``doorways.corridor_ratio``,
mapping/filter/corridor_doors.py)."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import SemmapConfig
from mapping.filter.corridor_doors import corridor_doors
from mapping.filter.doorways import Passages


def _corridor_then_door(corridor: float, door: float, stretches: int = 60) -> Passages:
    """A path of ``stretches`` stretches along a corridor ``corridor`` m wide, then one through a ``door`` m door."""
    p = Passages(slab=0.25)
    for k in range(stretches + 1):
        half = 0.5 * (door if k == stretches else corridor)
        p.add_scan(k, np.array([[0.0, half], [0.0, -half]]), 0.0)
    return p


def test_a_door_wider_than_the_doorway_width_is_a_doorway_beside_a_wide_corridor() -> None:
    # A 1.35 m door off a 3.2 m corridor (office_g's proportions): doorways.width (1.3 m) does not read it as a
    # doorway; with corridor_ratio 0.5 the width is 1.6 m and the node past it is past a doorway. Beside a 2.2 m
    # corridor 0.5 x 2.2 < 1.3, so the configuration is the one without the option.
    off = SemmapConfig()
    on = off.with_overrides({"doorways.corridor_ratio": 0.5})
    wide = _corridor_then_door(3.2, 1.35)
    assert corridor_doors(off, wide) is off
    assert not wide.past_door(60, door_width=corridor_doors(off, wide).doorways.width)
    assert corridor_doors(on, wide).doorways.width == pytest.approx(1.6)
    assert wide.past_door(60, door_width=corridor_doors(on, wide).doorways.width)
    assert corridor_doors(on, _corridor_then_door(2.2, 1.35)) is on
    assert corridor_doors(on, _corridor_then_door(3.2, 1.35, stretches=10)) is on  # too little corridor yet
