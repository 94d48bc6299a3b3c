"""The input caps through a real server (issue 16, finding 5): every route that takes records refuses the same
inputs, naming the field (``events[i].field``) or the upload, file and line (docs/io.md, Limits).

The numbers are written out here on purpose (2000 characters, 100000 ranges, the year 2200 either way from 1970, 4 MiB lines, 200x):
they are the documented contract, and a test that imported them would follow any change silently.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.server.service_helpers import ServerProcess, wait_for_job

ODOM = {"t": 1.0, "type": "odometry", "x": 0.0, "y": 0.0, "theta": 0.0}
SCAN = {"t": 1.0, "type": "scan", "angle_min": -1.0, "angle_increment": 1e-5, "range_min": 0.0, "range_max": 10.0}
T_REASON = "is outside -7258118400..7258118400 (seconds; Unix time of 2200-01-01 at most)"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    s = ServerProcess(tmp_path_factory.mktemp("caps") / "data")
    try:
        yield s
    finally:
        s.stop()


def _session(c: httpx.Client) -> str:
    return c.post("/api/sessions", json={"particles": 1}).json()["id"]


def test_event_batches_refuse_what_no_sensor_produces(server: ServerProcess) -> None:
    c = server.client()
    sid = _session(c)
    url = f"/api/sessions/{sid}/events"
    cases = [
        ([ODOM, {**ODOM, "t": 1e308}], f"events[1].t: 1e+308 {T_REASON}"),
        ([{**ODOM, "t": -1e300}], f"events[0].t: -1e+300 {T_REASON}"),
        ([{"t": 1.0, "type": "utterance", "text": "a" * 2001}], "events[0].text: String should have at most 2000 characters"),
        ([{**SCAN, "ranges": [1.0] * 100_001}], "events[0].ranges: 100001 ranges, more than 100000 per scan"),
    ]  # fmt: skip
    for events, detail in cases:
        r = c.post(url, json={"seq": 0, "events": events})
        assert (r.status_code, r.json()) == (422, {"detail": detail})
    # Nothing was stored, so the session is not bricked: ordinary events at ordinary times go on.
    ok = [ODOM, {**SCAN, "ranges": [1.0] * 100_000}, {"t": 2.0, "type": "utterance", "text": "b" * 2000}]
    r = c.post(url, json={"seq": 0, "events": ok})
    assert r.status_code == 200, r.text
    assert r.json()["next_seq"] == 3
    # The utterance route has the same cap.
    r = c.post(f"/api/sessions/{sid}/utterances", json={"text": "c" * 2001})
    assert (r.status_code, r.json()) == (422, {"detail": "text: String should have at most 2000 characters"})
    # ... and the same time bound: t = 1e300 was a 500 here (the event's own check raised inside the route).
    r = c.post(f"/api/sessions/{sid}/utterances", json={"text": "this is the kitchen", "t": 1e300})
    assert (r.status_code, r.json()) == (422, {"detail": "t: Input should be less than or equal to 7258118400"})


def _bomb() -> bytes:
    """A zip under 1 MiB holding a tour and 160 MiB of zeros."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("tour/tour.jsonl", json.dumps(ODOM) + "\n")
        zf.writestr("tour/noise.bin", os.urandom(512 * 1024), compress_type=zipfile.ZIP_STORED)
        with zf.open("tour/zeros.bin", "w", force_zip64=True) as fh:
            for _ in range(160):
                fh.write(bytes(1024**2))
    assert buf.tell() < 1024**2
    return buf.getvalue()


def _long_line() -> bytes:
    return json.dumps(ODOM).encode() + b"\n" + b'{"t": 2, "type": "utterance", "text": "' + b"a" * (4 * 1024**2)


UPLOADS = {
    "stamps.jsonl": (lambda: (json.dumps(ODOM) + "\n" + json.dumps({**ODOM, "t": 1e308}) + "\n").encode(),
                     lambda _: f"stamps.jsonl:2: t: 1e+308 {T_REASON}"),
    "words.jsonl": (lambda: json.dumps({"t": 1.0, "type": "utterance", "text": "w" * 2001}).encode() + b"\n",
                    lambda _: "words.jsonl:1: text: String should have at most 2000 characters"),
    "long.jsonl": (_long_line, lambda _: "long.jsonl:2: line longer than 4194304 bytes"),
    "photo.clf": (lambda: b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 64,
                  lambda _: "photo.clf:1: not a CARMEN log: binary data at column 1, and no line is a FLASER, "
                            "ROBOTLASER1 or ODOM message"),
    "bomb.zip": (_bomb, lambda data: f"bomb.zip: tour/zeros.bin: unpacked size exceeds {200 * len(data)} bytes "
                                     "(the cap for an archive of this size)"),
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(UPLOADS))
def test_log_uploads_fail_naming_the_upload_line_and_field(server: ServerProcess, name: str) -> None:
    make, error = UPLOADS[name]
    data = make()
    c = server.client()
    sid = _session(c)
    r = c.post(f"/api/sessions/{sid}/log", files={"file": (name, data)})
    assert r.status_code == 202, r.text
    row = wait_for_job(c, r.json()["job"], timeout_s=300)
    assert (row["state"], row["error"]) == ("failed", error(data))
    assert c.get(f"/api/sessions/{sid}").json()["events"] == 0


def test_an_imported_export_is_held_to_the_same_caps(server: ServerProcess) -> None:
    c = server.client()
    header = json.dumps({"type": "semmap.session", "particles": 1, "seed": 0})
    for rec, detail in [
        ({**ODOM, "t": 1e308}, f"file: s.jsonl:3: t: 1e+308 {T_REASON}"),
        ({"t": 1.0, "type": "utterance", "text": "u" * 2001}, "file: s.jsonl:3: text: String should have at most 2000 characters"),
    ]:  # fmt: skip
        body = "\n".join([header, json.dumps(ODOM), json.dumps(rec)]) + "\n"
        r = c.post("/api/sessions/import", files={"file": ("s.jsonl", body.encode())})
        assert (r.status_code, r.json()) == (422, {"detail": detail})
