"""Helpers of the service tests (a uniquely named module: every test folder has its own conftest)."""

from __future__ import annotations

import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import httpx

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
            [sys.executable, "-m", "mapping.cli", "serve", "--host", "127.0.0.1", "--port", str(self.port),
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


def route_archive(root: Path) -> bytes:
    """A route folder as the ``.tar.gz`` that ``POST /api/jobs/communities`` takes (one top folder ``route``)."""
    import io
    import tarfile

    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        tar.add(root, arcname="route")
    return buf.getvalue()


def wait_for_job(client: httpx.Client, job: str, *, timeout_s: float = 120.0) -> dict:
    """Poll ``GET /api/jobs/{job}`` until the job is done, failed or cancelled; returns its last row."""
    row: dict = {}
    for _ in range(int(timeout_s / 0.1)):
        row = client.get(f"/api/jobs/{job}").json()
        if row["state"] in ("done", "failed", "cancelled"):
            break
        time.sleep(0.1)
    return row


def sse_events(server: ServerProcess, url: str, *, timeout_s: float = 60.0, **kw) -> list[tuple[str, dict]]:
    """The ``(event, data)`` pairs of a server-sent event stream at ``url`` (``GET /api/jobs/{id}/events``), up to
    and including its ``end`` event; ``timeout_s`` bounds each read."""
    events = []
    with httpx.stream("GET", server.base + url, timeout=timeout_s, **kw) as r:
        assert r.status_code == 200, r.read()
        assert r.headers["content-type"].startswith("text/event-stream")
        kind = None
        for line in r.iter_lines():
            if line.startswith("event: "):
                kind = line[7:]
            elif line.startswith("data: "):
                events.append((kind, json.loads(line[6:])))
                if kind == "end":
                    break
    return events


def occupy_job_threads(client: httpx.Client, tour_archive: Path, *, threads: int = 2) -> list[str]:
    """Start ``threads`` log replays (slowed by the server's ``SEMMAP_LOG_BATCH_PAUSE_SECONDS``) so that every job
    thread is busy and the next job waits in the queue; returns their job ids."""
    jobs = []
    for _ in range(threads):
        sid = client.post("/api/sessions", json={"particles": 1}).json()["id"]
        with tour_archive.open("rb") as fh:
            jobs.append(client.post(f"/api/sessions/{sid}/log", files={"file": (tour_archive.name, fh)}).json()["job"])
    return jobs


def replay_export(export: str):  # type: ignore[no-untyped-def]
    """A session's mapper rebuilt in this process from its export (``GET …/export``), with the configuration a
    session of that many particles and that seed runs with (``SemmapConfig.for_run``)."""
    import json

    from mapping.config import SemmapConfig
    from mapping.corrections import withdrawn_corrections
    from mapping.events import event_from_record
    from mapping.semantic_graph import SemanticGraphMapper

    lines = [json.loads(x) for x in export.splitlines()]
    events = [None if rec.get("type") == "semmap.finish" else event_from_record(rec, file="export", line=i + 2)
              for i, rec in enumerate(lines[1:])]
    mapper = SemanticGraphMapper(SemmapConfig().for_run(particles=lines[0]["particles"], seed=lines[0]["seed"]),
                                 withdrawn_corrections=withdrawn_corrections(e for e in events if e is not None))
    for rec, event in zip(lines[1:], events):
        if rec.get("type") == "semmap.finish":
            mapper.finish()
        elif event is not None:
            mapper.push(event)
    return mapper


def narrated_session(client: httpx.Client, records: list[dict], *, particles: int, said: str) -> str:
    """A finished session of ``records`` with the utterance ``said`` posted halfway; returns its id."""
    sid = client.post("/api/sessions", json={"particles": particles, "seed": 0}).json()["id"]
    half = len(records) // 2
    post_tour(client, sid, records[:half])
    reply = client.post(f"/api/sessions/{sid}/utterances", json={"text": said}).json()
    assert reply["understood"], reply
    for i in range(half, len(records), 40):  # the utterance took seq `half`: the rest shift by one
        r = client.post(f"/api/sessions/{sid}/events", json={"seq": i + 1, "events": records[i : i + 40]})
        assert r.status_code == 200, r.text
    assert client.post(f"/api/sessions/{sid}/finish").json()["state"] == "finished"
    return sid


#: The sessions table before profiles (and before stored odometry delays): the columns every version has.
OLD_SESSION_COLUMNS = ("id TEXT PRIMARY KEY, name TEXT NOT NULL, created REAL NOT NULL, particles INTEGER NOT NULL, "
                       "seed INTEGER NOT NULL, language INTEGER NOT NULL")


def old_sessions_db(path: Path, columns: str, row: tuple[object, ...]) -> Path:
    """A store database written by an older server: a ``sessions`` table of ``columns`` (SQL) holding ``row``."""
    db = sqlite3.connect(path)
    db.execute(f"CREATE TABLE sessions ({columns})")
    db.execute(f"INSERT INTO sessions VALUES ({', '.join('?' * len(row))})", row)
    db.commit()
    db.close()
    return path
