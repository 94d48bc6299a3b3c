"""Issue 16, findings 3, 4, 8 and 10, on a real ``semmap serve``:

- 48 reads of a session whose mapper is far behind do not stall the service: ``/api/health`` and another
  session's read answer before any of them (they wait on the event loop, not in request threads);
- the session cap refuses one more with a message naming the limit, and past ``max_loaded_sessions`` the least
  recently used idle session is unloaded (its mapper process stops);
- an idle session is unloaded (its mapper process is gone) and the next read replays it to the same map;
- ``/simulate`` answers 202 before the tour is simulated (the job simulates it), and the job completes;
- a session created with ``"language": false`` ignores narration, as ``semmap map --no-language``.
"""

from __future__ import annotations

import hashlib
import io
import json
import tarfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import httpx
import psutil
import pytest

from tests.server.service_helpers import ServerProcess, post_tour, wait_for_job


@pytest.fixture
def start_server(tmp_path: Path):  # type: ignore[no-untyped-def]
    started: list[ServerProcess] = []

    def start(**env: str) -> ServerProcess:
        s = ServerProcess(tmp_path / f"data{len(started)}", env=env)
        started.append(s)
        return s

    yield start
    for s in started:
        s.stop()


def mapper_processes(server: ServerProcess) -> list[psutil.Process]:
    """The sessions' mapper processes: the children of the server's forkserver (no community job runs here)."""
    forkservers = [
        p for p in psutil.Process(server.proc.pid).children()
        if any("forkserver" in part for part in p.cmdline())
    ]  # fmt: skip
    return [c for f in forkservers for c in f.children() if c.status() != psutil.STATUS_ZOMBIE]


def wait_until(what: str, check: Callable[[], bool], *, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not check():
        assert time.monotonic() < deadline, f"not within {timeout:g} s: {what}"
        time.sleep(0.1)


def map_hash(c: httpx.Client, sid: str) -> str:
    r = c.get(f"/api/sessions/{sid}/map")
    assert r.status_code == 200, r.text
    return hashlib.sha256(r.content).hexdigest()


def test_slow_reads_of_a_busy_session_leave_health_and_other_sessions_answering(start_server, tour_records) -> None:
    # Reads wait up to 900 s for the mapper (the default is 120 s): here they must wait until the test lets go.
    server = start_server(SEMMAP_READ_WAIT_SECONDS="900")
    c = server.client()
    other = c.post("/api/sessions", json={"particles": 1}).json()["id"]
    post_tour(c, other, tour_records[:100])
    assert c.get(f"/api/sessions/{other}/regions").status_code == 200  # loaded and caught up
    before = {p.pid for p in mapper_processes(server)}
    # The busy session: its mapper process is started, then stopped (SIGSTOP) so it cannot catch up however fast
    # this machine is, then a whole tour is acknowledged at once. Every read of it must wait.
    busy = c.post("/api/sessions", json={"particles": 40}).json()["id"]
    post_tour(c, busy, tour_records[:20])
    assert c.get(f"/api/sessions/{busy}/regions").status_code == 200
    (mapper,) = [p for p in mapper_processes(server) if p.pid not in before]
    mapper.suspend()
    try:
        post_tour(c, busy, tour_records, batch=1000, start=20)
        done: list[str] = []
        errors: list[BaseException] = []
        lock = threading.Lock()
        started = threading.Semaphore(0)
        n_slow = 48  # more than AnyIO's 40 request threads

        def get(name: str, path: str) -> None:
            try:
                hooks = {"request": [lambda _r: started.release()]} if name == "slow" else {}
                with httpx.Client(base_url=server.base, headers=c.headers, timeout=900, event_hooks=hooks) as cc:
                    r = cc.get(path)
                assert r.status_code == 200, (name, r.status_code, r.text)
                with lock:
                    done.append(name)
            except BaseException as exc:  # re-raised in the test's thread below
                errors.append(exc)

        slow = [threading.Thread(target=get, args=("slow", f"/api/sessions/{busy}/map")) for _ in range(n_slow)]
        for t in slow:
            t.start()
        for _ in range(n_slow):
            assert started.acquire(timeout=120)
        time.sleep(1.0)  # let the last of them reach the server
        quick = [threading.Thread(target=get, args=(name, path)) for name, path in
                 (("health", "/api/health"), ("other", f"/api/sessions/{other}/regions"))]  # fmt: skip
        for t in quick:
            t.start()
        for t in quick:
            t.join(timeout=600)
        if errors:
            raise errors[0]
        # Both quick requests were answered while all 48 reads of the stopped session still wait.
        assert sorted(done) == ["health", "other"], done
    finally:
        mapper.resume()
    for t in slow:
        t.join(timeout=900)
    if errors:
        raise errors[0]
    assert done.count("slow") == n_slow  # and once the mapper runs again, every waiting read is answered


def test_session_caps_refuse_or_unload_with_a_message_naming_the_limit(start_server, tour_records) -> None:
    server = start_server(SEMMAP_MAX_SESSIONS="3", SEMMAP_MAX_LOADED_SESSIONS="2")
    c = server.client()
    ids = [c.post("/api/sessions", json={"particles": 1}).json()["id"] for _ in range(3)]
    refused = c.post("/api/sessions", json={"particles": 1})
    assert refused.status_code == 409
    assert refused.json() == {"detail": "sessions: the server holds 3 sessions, its limit (max_sessions = 3); delete one first"}
    assert mapper_processes(server) == []  # created, not yet used: no mapper started
    hashes = {}
    for sid in ids:
        post_tour(c, sid, tour_records[:120])
        hashes[sid] = map_hash(c, sid)
        assert len(mapper_processes(server)) <= 2
    states = {row["id"]: row["state"] for row in c.get("/api/sessions").json()}  # the list loads none
    assert states[ids[0]] == "stored" and states[ids[2]] == "ready", states  # the least recently used made room
    assert map_hash(c, ids[0]) == hashes[ids[0]]  # reloaded by replay, the same map
    assert c.delete(f"/api/sessions/{ids[1]}").status_code == 204
    assert c.post("/api/sessions", json={"particles": 1}).status_code == 201


def test_an_idle_session_is_unloaded_and_reloaded_with_the_same_map(start_server, tour_records) -> None:
    server = start_server(SEMMAP_SESSION_IDLE_SECONDS="2")
    c = server.client()
    sid = c.post("/api/sessions", json={"particles": 3, "seed": 0}).json()["id"]
    post_tour(c, sid, tour_records[:300])
    before = map_hash(c, sid)
    assert len(mapper_processes(server)) == 1
    wait_until("the idle session's mapper process stops", lambda: mapper_processes(server) == [])
    assert [row["state"] for row in c.get("/api/sessions").json()] == ["stored"]
    assert map_hash(c, sid) == before
    assert len(mapper_processes(server)) == 1
    # It maps on after the reload as if it had never left.
    post_tour(c, sid, tour_records, start=300)
    c.post(f"/api/sessions/{sid}/finish")
    other = c.post("/api/sessions", json={"particles": 3, "seed": 0}).json()["id"]
    post_tour(c, other, tour_records)
    c.post(f"/api/sessions/{other}/finish")
    without = lambda doc: {**doc, "provenance": None}  # noqa: E731
    assert without(c.get(f"/api/sessions/{sid}/map").json()) == without(c.get(f"/api/sessions/{other}/map").json())


def _archive(tmp_path: Path, records: list[dict]) -> Path:
    path = tmp_path / "tour.tar.gz"
    data = "".join(json.dumps(r) + "\n" for r in records).encode()
    with tarfile.open(path, "w:gz") as tar:
        info = tarfile.TarInfo("tour/tour.jsonl")
        info.size = len(data)
        tar.addfile(info, io.BytesIO(data))
    return path


def test_simulate_answers_before_the_tour_is_simulated(start_server, tour_records, tmp_path) -> None:
    server = start_server(SEMMAP_LOG_BATCH_PAUSE_SECONDS="0.3")
    c = server.client()
    archive = _archive(tmp_path, tour_records)
    blobs = server.data / "blobs"
    # Both job threads busy with slowed replays: the simulate job waits in the queue.
    busy = []
    for _ in range(2):
        sid = c.post("/api/sessions", json={"particles": 1}).json()["id"]
        with archive.open("rb") as fh:
            busy.append(c.post(f"/api/sessions/{sid}/log", files={"file": (archive.name, fh)}).json()["job"])
    wait_until("both replays run", lambda: all(c.get(f"/api/jobs/{j}").json()["state"] == "running" for j in busy))
    sid = c.post("/api/sessions", json={"particles": 1}).json()["id"]
    r = c.post(f"/api/sessions/{sid}/simulate", json={"seed": 2, "rooms": 1})
    assert r.status_code == 202, r.text
    job = r.json()["job"]
    row = c.get(f"/api/jobs/{job}").json()
    assert (row["state"], row["filename"]) == ("queued", "simulated-seed2-rooms1.jsonl")
    assert list(blobs.glob("*.jsonl")) == []  # nothing simulated yet: the job will do it
    for j in busy:
        c.delete(f"/api/jobs/{j}")
    row = wait_for_job(c, job, timeout_s=300)
    assert row["state"] == "done", row
    assert len(list(blobs.glob("*.jsonl"))) == 1
    info = c.get(f"/api/sessions/{sid}").json()
    assert info["events"] > 100 and c.get(f"/api/jobs/{job}/result").status_code == 200


def test_a_language_false_session_ignores_narration(start_server, tour_records) -> None:
    server = start_server()
    c = server.client()

    def session(language: bool, say: bool) -> dict:
        sid = c.post("/api/sessions", json={"particles": 3, "seed": 0, "language": language}).json()["id"]
        post_tour(c, sid, tour_records[:400])
        if say:
            said = c.post(f"/api/sessions/{sid}/utterances", json={"text": "this is the kitchen"})
            assert said.status_code == 200, said.text
        return {k: v for k, v in c.get(f"/api/sessions/{sid}/map").json().items() if k != "provenance"}

    silent = session(False, False)
    assert session(False, True) == silent  # heard but not grounded
    assert session(True, True)["regions"] != silent["regions"]  # grounded: the labels move
