"""Fixtures of the service tests: a small simulated tour, and a real ``semmap serve`` on a free loopback port."""

from __future__ import annotations

import json
import subprocess
import sys
import tarfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from service_helpers import ROOT, ServerProcess


@pytest.fixture(autouse=True, scope="session")
def _patient_browser_expectations() -> None:
    """Playwright's ``expect`` waits 5 s by default; on a busy 2-core machine creating a session (a forked mapper)
    can take longer, so every browser assertion here waits up to a minute. A failure still fails, only later."""
    try:
        from playwright.sync_api import expect
    except ImportError:
        return
    expect.set_options(timeout=60_000)


@pytest.fixture
def start_server(tmp_path: Path) -> Iterator[Callable[..., ServerProcess]]:
    started: list[ServerProcess] = []

    def start(data: Path | None = None, **kw: object) -> ServerProcess:
        s = ServerProcess(data or tmp_path / "data", **kw)  # type: ignore[arg-type]
        started.append(s)
        return s

    yield start
    for s in started:
        s.stop()


@pytest.fixture
def server(start_server: Callable[..., ServerProcess]) -> ServerProcess:
    return start_server()


@pytest.fixture(scope="session")
def tour_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A one-room simulated tour (about 220 scans, 30 nodes)."""
    from mapping.config import SimulationConfig
    from mapping.simulation.generated_floor import generated_floor
    from mapping.simulation.simulator import simulate_tour

    out = tmp_path_factory.mktemp("tour") / "tour"
    tour = simulate_tour(generated_floor(seed=1), config=SimulationConfig(tour_rooms=1), rng=np.random.default_rng(1))
    tour.write(out)
    return out


@pytest.fixture(scope="session")
def tour_archive(tour_dir: Path) -> Path:
    path = tour_dir.parent / "tour.tar.gz"
    with tarfile.open(path, "w:gz") as tar:
        tar.add(tour_dir / "tour.jsonl", arcname="tour/tour.jsonl")
    return path


@pytest.fixture(scope="session")
def tour_records(tour_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (tour_dir / "tour.jsonl").read_text().splitlines() if line.strip()]


@pytest.fixture(scope="session")
def cli_map(tour_dir: Path, tour_archive: Path) -> Callable[[Path], dict]:
    """``semmap map PATH --particles 3 --seed 0`` run as the real command; the map JSON (cached per path)."""
    cache: dict[Path, dict] = {}

    def run(path: Path) -> dict:
        if path not in cache:
            out = path.parent / (path.name.replace(".", "_") + "-map.json")
            subprocess.run(
                [sys.executable, "-m", "mapping.cli", "map", str(path), "--particles", "3",
                 "--seed", "0", "--out", str(out), "--trajectory", str(out.with_suffix(".tum"))],
                cwd=ROOT, check=True, capture_output=True,
            )  # fmt: skip
            cache[path] = json.loads(out.read_text())
        return cache[path]

    return run


