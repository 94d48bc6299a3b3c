"""A small simulated tour shared by the simulator tests (generated floor, 3 rooms)."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import SimulationConfig
from mapping.simulation import generated_floor, simulate_tour
from mapping.simulation.simulator import Tour


@pytest.fixture(scope="session")
def small_config() -> SimulationConfig:
    return SimulationConfig(tour_rooms=3, revisit_fraction=0.5, narration_per_room=1.0)


@pytest.fixture(scope="session")
def small_tour(small_config: SimulationConfig) -> Tour:
    return simulate_tour(generated_floor(seed=5), config=small_config, rng=np.random.default_rng(11))

