"""A log job's progress follows the mapper, not the store: storing a log takes milliseconds, mapping it seconds."""

from __future__ import annotations

import io
import json
import tarfile
import time
from pathlib import Path

from tests.server.service_helpers import ServerProcess


def test_a_log_job_is_done_only_when_the_mapper_applied_its_events(tmp_path: Path, tour_records: list[dict]) -> None:
    buf = io.BytesIO()
    body = "".join(json.dumps(r) + "\n" for r in tour_records).encode()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        info = tarfile.TarInfo("tour/tour.jsonl")
        info.size = len(body)
        tar.addfile(info, io.BytesIO(body))
    total = len(tour_records)
    server = ServerProcess(tmp_path / "data")
    try:
        c = server.client()
        sid = c.post("/api/sessions", json={"particles": 8, "seed": 0}).json()["id"]
        r = c.post(f"/api/sessions/{sid}/log", files={"file": ("tour.tar.gz", buf.getvalue())})
        assert r.status_code == 202, r.text
        job = r.json()["job"]
        seen = []
        deadline = time.monotonic() + 600
        while True:
            row = c.get(f"/api/jobs/{job}").json()
            session = c.get(f"/api/sessions/{sid}").json()  # read after the job: applied can only have grown
            seen.append((row["state"], row["progress"], session["applied"], session["events"]))
            # The progress never runs ahead of the records the mapper has applied.
            assert row["progress"] <= min(session["applied"], total) / total + 1e-9, seen[-5:]
            if row["state"] in ("done", "failed", "cancelled"):
                break
            assert time.monotonic() < deadline, seen[-5:]
            time.sleep(0.05)
        assert row["state"] == "done" and row["progress"] == 1.0, row
        # Done means mapped: every stored record (the log's events and the closing finish) has been applied.
        assert session["applied"] == session["events"] == total + 1, seen[-5:]
        assert any(state == "running" and stored > applied for state, _, applied, stored in seen), (
            "the mapper was never behind the store: the test would prove nothing"
        )
    finally:
        server.stop()
