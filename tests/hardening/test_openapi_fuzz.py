"""schemathesis against the running server's /openapi.json: no 5xx, no response outside the documented schema.

A request that takes longer than 30 s counts as a failure of its route (schemathesis reports it as a
non-fatal ReadTimeout error). A real ``semmap serve`` on a free loopback port, the bearer token supplied, a bounded number of examples per
operation and a fixed seed. Failures are reported per route (operation label and check) in the assertion
message, so a regression names the route rather than a count. Two streaming routes are left out because a
fuzzer's request to them does not end until the stream does: ``GET /api/jobs/{job_id}/events`` (SSE, open
until the job ends) and ``GET /api/sessions/{session_id}/viewer`` (a proxied viser page / websocket); both
are tested by tests/server/.

A read of a session whose mapper is still behind answers 503 with Retry-After once ``read_wait_seconds`` has passed
(the server's designed "busy", docs/service.md), as does a request for a loaded-session slot while all are busy. The
fuzzer creates sessions of many particles and replays large simulated tours into them, so on a busy machine such a
read would wait out the default 120 s and the request time out; the server here waits 5 s, and 503 counts as an
answer (every other 5xx still fails the route, and a 500 in the server's log fails the test).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.server.service_helpers import TOKEN, ServerProcess

EXAMPLES = 8
#: seconds a read waits for a busy session's mapper before its 503 (the server's default is 120 s)
READ_WAIT_S = 5
STREAMS = ("/api/jobs/{job_id}/events", "/api/sessions/{session_id}/viewer")


def failures(ndjson: Path) -> dict[str, set[str]]:
    """{operation label: {failed check, or "error"}} from schemathesis' NDJSON event log (ScenarioFinished)."""
    out: dict[str, set[str]] = {}
    for line in ndjson.read_text().splitlines():
        event = json.loads(line) if line.strip() else {}
        problem = event.get("NonFatalError")  # e.g. a request that timed out: named with its type and message
        if problem is not None:
            value = problem.get("value") or {}
            out.setdefault(problem.get("label", "?"), set()).add(f"{value.get('type')}: {value.get('message')}")
        scenario = event.get("ScenarioFinished")
        if scenario is None:
            continue
        recorder = scenario.get("recorder") or {}
        label = recorder.get("label", "?")
        for checks in (recorder.get("checks") or {}).values():
            for check in checks:
                if str(check.get("status", "")).lower() != "success":
                    out.setdefault(label, set()).add(check["name"])
        if str(scenario.get("status", "")).lower() in ("failure", "error"):
            out.setdefault(label, set()).add(str(scenario["status"]).lower())
    return out


@pytest.mark.slow
def test_no_server_errors_and_no_schema_violations(tmp_path: Path) -> None:
    server = ServerProcess(tmp_path / "data", env={"SEMMAP_MAX_UPLOAD_BYTES": str(4 << 20),
                                                   "SEMMAP_READ_WAIT_SECONDS": str(READ_WAIT_S)})
    report = tmp_path / "events.ndjson"
    config = tmp_path / "schemathesis.toml"
    config.write_text('[checks.not_a_server_error]\nexpected-statuses = ["2XX", "3XX", "4XX", "503"]\n')
    try:
        args = [str(Path(sys.executable).parent / "schemathesis"), "--config-file", str(config), "run",
                server.base + "/openapi.json",
                "-H", f"Authorization: Bearer {TOKEN}", "-c", "not_a_server_error,response_schema_conformance",
                "-n", str(EXAMPLES), "--seed", "1", "--phases", "examples,coverage,fuzzing",
                "--request-timeout", "30", "--report", "ndjson", "--report-ndjson-path", str(report)]  # fmt: skip
        for path in STREAMS:
            args += ["--exclude-path", path]
        r = subprocess.run(args, capture_output=True, text=True, timeout=420)
    finally:
        server.stop()
    assert report.is_file(), r.stdout[-3000:] + r.stderr[-2000:]
    failed = failures(report)
    assert not failed, "failing routes: " + "; ".join(f"{op}: {', '.join(sorted(c))}" for op, c in sorted(failed.items()))
    assert r.returncode == 0, r.stdout[-4000:]
    assert " 500 Internal Server Error" not in server.log_text()
    cases = sum(line.count('"ScenarioFinished"') for line in report.read_text().splitlines())
    assert cases >= 27, f"schemathesis ran only {cases} operations"


def test_failure_parser_names_the_route(tmp_path: Path) -> None:
    """The report reader above must see a failed check, or the fuzz test could never fail."""
    ev = {"ScenarioFinished": {"status": "failure", "recorder": {"label": "GET /api/x", "checks": {
        "c1": [{"name": "not_a_server_error", "status": "failure"}, {"name": "response_schema_conformance",
                                                                    "status": "success"}]}}}}  # fmt: skip
    ok = {"ScenarioFinished": {"status": "success", "recorder": {"label": "GET /api/y", "checks": {}}}}
    path = tmp_path / "ev.ndjson"
    slow = {"NonFatalError": {"label": "DELETE /api/z", "value": {"type": "ReadTimeout", "message": "timed out"}}}
    path.write_text("\n".join(json.dumps(e) for e in (ev, ok, slow)) + "\n")
    assert failures(path) == {"GET /api/x": {"not_a_server_error", "failure"}, "DELETE /api/z": {"ReadTimeout: timed out"}}
