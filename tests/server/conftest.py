"""Fixtures of the service tests: a small simulated tour, and a real ``semmap serve`` on a free loopback port."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tarfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest

TOKEN = "test-token-0123456789"
ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class ServerProcess:
    """``semmap serve`` as a child process (so a test can kill -9 it)."""

    def __init__(self, data: Path, *, env: dict[str, str] | None = None) -> None:
        self.data = data
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        full_env = {**os.environ, "SEMMAP_TOKEN": TOKEN, **(env or {})}
        self.log = open(data.parent / f"server-{self.port}.log", "w")  # noqa: SIM115
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "server.cli", "serve", "--host", "127.0.0.1", "--port", str(self.port),
             "--data", str(data)],
            cwd=ROOT, env=full_env, stdout=self.log, stderr=subprocess.STDOUT,
        )  # fmt: skip
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited with {self.proc.returncode}: {self.log_text()}")
            try:
                if httpx.get(self.base + "/api/health", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                time.sleep(0.1)
        raise RuntimeError("server did not start: " + self.log_text())

    def log_text(self) -> str:
        if not self.log.closed:
            self.log.flush()
        return (self.data.parent / f"server-{self.port}.log").read_text()[-3000:]

    def client(self, *, auth: bool = True) -> httpx.Client:
        headers = {"Authorization": f"Bearer {TOKEN}"} if auth else {}
        return httpx.Client(base_url=self.base, headers=headers, timeout=120)

    def kill9(self) -> None:
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=10)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()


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
                [sys.executable, "-c", "from server.cli import main; main()", "map", str(path), "--particles", "3",
                 "--seed", "0", "--out", str(out), "--trajectory", str(out.with_suffix(".tum"))],
                cwd=ROOT, check=True, capture_output=True,
            )  # fmt: skip
            cache[path] = json.loads(out.read_text())
        return cache[path]

    return run


def post_tour(client: httpx.Client, session: str, records: list[dict], *, batch: int = 40, start: int = 0) -> int:
    """Post records[start:] in batches; returns the next seq."""
    seq = start
    for i in range(start, len(records), batch):
        r = client.post(f"/api/sessions/{session}/events", json={"seq": i, "events": records[i : i + batch]})
        assert r.status_code == 200, r.text
        seq = r.json()["next_seq"]
    return seq


def without_input(doc: dict) -> dict:
    return {**doc, "provenance": {k: v for k, v in doc["provenance"].items() if k != "input"}}
