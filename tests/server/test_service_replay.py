"""Persistence: kill -9 the server mid-tour and mid-upload; after a restart the map equals the uninterrupted one."""

from __future__ import annotations

import time

import httpx
from service_helpers import post_tour, without_input


def _wait_job(c: httpx.Client, job: str, *, timeout: float = 120) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        row = c.get(f"/api/jobs/{job}").json()
        if row["state"] in ("done", "failed", "cancelled"):
            return row
        time.sleep(0.1)
    raise AssertionError(f"job {job} did not end: {row}")


def test_kill9_mid_tour_loses_nothing_acknowledged(start_server, tmp_path, tour_dir, tour_records, cli_map) -> None:
    data = tmp_path / "data"
    first = start_server(data)
    c = first.client()
    sid = c.post("/api/sessions", json={"particles": 3, "seed": 0}).json()["id"]
    acked = post_tour(c, sid, tour_records[:300], batch=25)
    first.kill9()
    # A client that lost track resends from 0: the server tells it where to go on.
    second = start_server(data)
    c = second.client()
    assert c.get(f"/api/sessions/{sid}").json()["events"] == acked == 300
    retry = c.post(f"/api/sessions/{sid}/events", json={"seq": 350, "events": tour_records[350:360]})
    assert retry.status_code == 409 and retry.json()["next_seq"] == 300
    post_tour(c, sid, tour_records, batch=25, start=300)
    c.post(f"/api/sessions/{sid}/finish")
    assert without_input(c.get(f"/api/sessions/{sid}/map").json()) == without_input(cli_map(tour_dir))


def test_kill9_mid_upload_resumes_the_replay(start_server, tmp_path, tour_archive, tour_records, cli_map) -> None:
    data = tmp_path / "data"
    first = start_server(data, env={"SEMMAP_LOG_BATCH_PAUSE_SECONDS": "0.2"})
    c = first.client()
    sid = c.post("/api/sessions", json={"particles": 3, "seed": 0}).json()["id"]
    with tour_archive.open("rb") as fh:
        job = c.post(f"/api/sessions/{sid}/log", files={"file": (tour_archive.name, fh)}).json()["job"]
    # Killed while the log is being stored: the session's stored events (not the job's progress, which counts what
    # the mapper applied and moves in whole bursts) are past 30 % and short of the whole log.
    deadline = time.monotonic() + 120
    while (stored := c.get(f"/api/sessions/{sid}").json()["events"]) < 0.3 * len(tour_records):
        assert time.monotonic() < deadline
        time.sleep(0.05)
    row = c.get(f"/api/jobs/{job}").json()
    first.kill9()
    assert stored < len(tour_records) and row["state"] == "running" and row["progress"] < 1.0, (stored, row)
    second = start_server(data)
    c = second.client()
    done = _wait_job(c, job)
    assert done["state"] == "done", done
    doc = c.get(f"/api/jobs/{job}/result").json()
    # One uploaded log and nothing else: even provenance.input equals `semmap map FILE`.
    assert doc == cli_map(tour_archive)
    assert c.get(f"/api/sessions/{sid}/map").json() == doc
