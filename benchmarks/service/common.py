"""What the service benchmarks share: a free loopback port and a simulated tour cut into one post per scan."""

from __future__ import annotations

import socket

import numpy as np

TOKEN = "bench-token"


def free_port() -> int:
    """A free TCP port on 127.0.0.1 (the benchmarks' server listens there only)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def tour_ticks(seed: int) -> list[list[dict]]:  # type: ignore[type-arg]
    """A 3-room simulated tour's records, one group per scan: the odometry (and anything else) since the last scan,
    then the scan."""
    from mapping.config import SimulationConfig
    from mapping.simulation.generated_floor import generated_floor
    from mapping.simulation.simulator import simulate_tour

    tour = simulate_tour(generated_floor(seed=seed), config=SimulationConfig(tour_rooms=3), rng=np.random.default_rng(seed))
    ticks: list[list[dict]] = [[]]  # type: ignore[type-arg]
    for ev in tour.events:
        ticks[-1].append(ev.to_record())
        if ticks[-1][-1]["type"] == "scan":
            ticks.append([])
    return [t for t in ticks if t]
