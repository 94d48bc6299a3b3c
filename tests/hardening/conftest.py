"""Fixtures of the hardening tests: small simulated tours and a real 2-worker Dask LocalCluster on loopback."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def semmap(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    """The real console command (``mapping.cli:main``), as a child process."""
    return subprocess.run(
        [sys.executable, "-m", "mapping.cli", *args],
        cwd=ROOT, check=check, capture_output=True, text=True,
    )  # fmt: skip


@pytest.fixture(scope="session")
def tours(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three one-room simulated tours (15-30 nodes each) in one folder."""
    from mapping.config import SimulationConfig
    from mapping.simulation.generated_floor import generated_floor
    from mapping.simulation.simulator import simulate_tour

    root = tmp_path_factory.mktemp("tours") / "tours"
    for i in range(3):
        tour = simulate_tour(
            generated_floor(seed=i + 1), config=SimulationConfig(tour_rooms=1), rng=np.random.default_rng(i + 1)
        )
        tour.write(root / f"t{i:02d}")
    return root


@pytest.fixture(scope="session")
def cluster() -> Iterator[object]:
    """A real Dask LocalCluster: 2 worker processes, 1 thread each, loopback only, no dashboard."""
    from distributed import LocalCluster

    from mapping.batch.engine import LOOPBACK_HTTP

    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
        scheduler_kwargs=LOOPBACK_HTTP,
    ) as c:
        yield c


@pytest.fixture(scope="session")
def tour_records(tmp_path_factory: pytest.TempPathFactory) -> list[dict]:
    """The records of a one-room simulated tour (about 220 scans), as the service tests post them."""
    import json

    from mapping.config import SimulationConfig
    from mapping.simulation.generated_floor import generated_floor
    from mapping.simulation.simulator import simulate_tour

    out = tmp_path_factory.mktemp("tour") / "tour"
    simulate_tour(generated_floor(seed=1), config=SimulationConfig(tour_rooms=1), rng=np.random.default_rng(1)).write(out)
    return [json.loads(line) for line in (out / "tour.jsonl").read_text().splitlines() if line.strip()]
