"""``generated_floor(hall_width=...)``: office floors whose corridors are halls as wide as an open area (the laser
classifier's training floors for buildings like freiburg-101, whose hallway is ~8.8 m wide)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from mapping.simulation.generated_floor import CORRIDOR_WIDTH, generated_floor


@pytest.mark.parametrize("seed", [300, 301, 302])
def test_wide_hall_floor_has_halls_as_wide_as_asked(seed: int) -> None:
    f = generated_floor(seed=seed, hall_width=(6.0, 10.0))
    halls = [r for r in f.rooms if r.category == "hallway"]
    assert len(halls) == 3 and all(r.appearance == "hallway" for r in halls)
    # The two long corridors: measured width (twice the largest clearance) inside the asked range, still long.
    corridors = sorted(halls, key=lambda r: r.area)[-2:]
    assert all(5.8 <= r.width <= 10.2 and r.elongation > 2.5 for r in corridors), [(r.width, r.elongation)
                                                                                 for r in corridors]
    assert all(r.width > 2.0 * CORRIDOR_WIDTH[1] for r in corridors)
    _, n = ndimage.label(~f.occupied)
    assert n == 1
    assert f.name == f"generated-wide-{seed}" and f.meta["hall_width"] == "6-10"


def test_default_floor_is_unchanged_by_the_option() -> None:
    a, b = generated_floor(seed=4), generated_floor(seed=4, hall_width=None)
    assert np.array_equal(a.occupied, b.occupied) and np.array_equal(a.room_index, b.room_index)
    assert all(CORRIDOR_WIDTH[0] - 0.1 <= r.width <= CORRIDOR_WIDTH[1] + 0.1
               for r in a.rooms[:2])
