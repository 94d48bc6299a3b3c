"""The short simulated tour (generated floor 1, one room visited) that the belief and correction tests map."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mapping.config import SimulationConfig


def write_one_room_tour(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tour folder (``tour.jsonl`` and its files), written once per test module."""
    from mapping.simulation.generated_floor import generated_floor
    from mapping.simulation.simulator import simulate_tour

    out = tmp_path_factory.mktemp("tour") / "tour"
    simulate_tour(generated_floor(seed=1), config=SimulationConfig(tour_rooms=1), rng=np.random.default_rng(1)).write(out)
    return out
