"""Small simulated tours the language tests map (simulated once per session and shared)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from mapping.config import SimulationConfig
from mapping.simulation import generated_floor, simulate_tour


@pytest.fixture(scope="session")
def small_tour(tmp_path_factory: pytest.TempPathFactory) -> Callable[[int], Path]:
    """``small_tour(rooms)``: the tour folder of generated floor 1 visiting ``rooms`` rooms (seed 1); read it only."""
    made: dict[int, Path] = {}

    def tour(rooms: int) -> Path:
        if rooms not in made:
            out = tmp_path_factory.mktemp("tour") / f"small{rooms}"
            simulate_tour(generated_floor(seed=1), config=SimulationConfig(tour_rooms=rooms),
                          rng=np.random.default_rng(1)).write(out)
            made[rooms] = out
        return made[rooms]

    return tour
