"""A ``robust`` session given a whole log by upload estimates the laser-odometry delay from it first, as
``semmap map --profile robust`` does (``nodes.odometry_delay_auto``, server/log_replay.py), stores it with the
session (a restart and an import map with it) and shows it; a session fed live has none (docs/rest-api.md)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from service_helpers import (
    OLD_SESSION_COLUMNS, ROOT, old_sessions_db, post_tour, sse_events, wait_for_job, without_input,
)

from server.log_replay import ESTIMATING, MAPPING
from server.store import Store

#: The simulated tour's scans are stamped this late against its odometry (the estimator's grid step is 0.01 s).
DELAY_S = 0.1
GRID_STEP_S = 0.01


@pytest.fixture(scope="module")
def delayed_log(tour_records: list[dict], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The simulated tour with every scan stamped ``DELAY_S`` late (the odometry at its own stamps), in time order."""
    records = sorted(({**r, "t": r["t"] + DELAY_S} if r["type"] == "scan" else r for r in tour_records),
                     key=lambda r: r["t"])
    path = tmp_path_factory.mktemp("delayed") / "delayed.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    return path


def _cli_map(log: Path) -> dict:
    out = log.with_name("cli-map.json")
    subprocess.run([sys.executable, "-m", "mapping.cli", "map", str(log), "--profile", "robust", "--particles", "2",
                    "--seed", "0", "--out", str(out)], cwd=ROOT, check=True, capture_output=True)
    return json.loads(out.read_text())


def test_an_uploaded_log_is_mapped_with_its_estimated_delay_like_the_cli(start_server, tmp_path, delayed_log) -> None:
    data = tmp_path / "data"
    first = start_server(data)
    c = first.client()
    sid = c.post("/api/sessions", json={"particles": 2, "profile": "robust"}).json()["id"]
    assert c.get(f"/api/sessions/{sid}").json()["odometry_delay_s"] is None
    with delayed_log.open("rb") as fh:
        created = c.post(f"/api/sessions/{sid}/log", files={"file": (delayed_log.name, fh)}).json()
    # The job's event stream carries its stage as it changes: the estimate first, then the mapping.
    events = sse_events(first, created["events_url"], timeout_s=900)
    stages = [d["stage"] for kind, d in events if kind == "progress" and "stage" in d]
    assert [s for i, s in enumerate(stages) if i == 0 or stages[i - 1] != s] == [ESTIMATING, MAPPING], events
    done = wait_for_job(c, created["job"], timeout_s=900)
    assert (done["state"], done["stage"]) == ("done", "mapping"), (done, first.log_text()[-4000:])
    delay = c.get(f"/api/sessions/{sid}").json()["odometry_delay_s"]
    assert delay is not None and abs(delay - DELAY_S) <= GRID_STEP_S + 1e-9
    served = c.get(f"/api/sessions/{sid}/map").json()
    recorded = served["provenance"]["config"]["nodes"]
    assert (recorded["odometry_delay_auto"], recorded["odometry_delay_s"]) == (False, delay)
    cli = _cli_map(delayed_log)
    assert cli["provenance"]["config"]["nodes"]["odometry_delay_s"] == delay
    assert without_input(served) == without_input(cli)  # the same config, node poses and regions as the CLI's map
    export = c.get(f"/api/sessions/{sid}/export").text
    assert json.loads(export.splitlines()[0])["odometry_delay_s"] == delay
    imported = c.post("/api/sessions/import", files={"file": ("s.jsonl", export.encode())}).json()
    assert imported["odometry_delay_s"] == delay
    first.stop()
    # A restart reads the delay from the store and maps the session's records with it again: the same map.
    second = start_server(data)
    c = second.client()
    assert c.get(f"/api/sessions/{sid}").json()["odometry_delay_s"] == delay
    assert without_input(c.get(f"/api/sessions/{sid}/map").json()) == without_input(served)


def test_a_session_fed_live_keeps_no_delay(server, tour_records) -> None:
    c = server.client()
    sid = c.post("/api/sessions", json={"particles": 1, "profile": "robust"}).json()["id"]
    post_tour(c, sid, tour_records[:120])
    nodes = c.get(f"/api/sessions/{sid}/map").json()["provenance"]["config"]["nodes"]
    assert c.get(f"/api/sessions/{sid}").json()["odometry_delay_s"] is None
    assert (nodes["odometry_delay_auto"], nodes["odometry_delay_s"]) == (False, 0.0)


def test_a_database_from_before_estimated_delays_reads_none(tmp_path: Path) -> None:
    old_sessions_db(tmp_path / "semmap.db", OLD_SESSION_COLUMNS + ", profile TEXT NOT NULL DEFAULT 'paper'",
                    ("s1", "old", 1.0, 3, 0, 1, "robust"))
    store = Store(tmp_path / "semmap.db", tmp_path / "blobs")
    try:
        row = store.session("s1")
        assert row is not None and (row.profile, row.odometry_delay_s) == ("robust", None)
        store.set_odometry_delay("s1", 0.12)
        assert store.session("s1").odometry_delay_s == 0.12  # type: ignore[union-attr]
    finally:
        store.close()
