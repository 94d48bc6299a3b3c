"""Issue 16 finding 2: nothing costly before authentication, and every body counted against its limit.

A real ``semmap serve`` on loopback with small limits (JSON 4 MiB, uploads 16 MiB) and its own
``TMPDIR``, so the bytes the server holds are measurable: its resident memory (``/proc/<pid>``:
current RSS while the body streams, and the high-water mark ``VmHWM`` after) and the sizes of the
files it holds open under that ``TMPDIR`` (multipart spools are unlinked temp files, invisible in
a directory listing) or keeps in its data folder.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest

from tests.server.service_helpers import TOKEN, ServerProcess

MIB = 1 << 20
JSON_LIMIT = 4 * MIB
UPLOAD_LIMIT = 16 * MIB
#: What the server may hold beyond a limit: uvicorn's read buffer, a spool's last block, allocator slack.
SLACK = 24 * MIB


def _vm(pid: int, field: str) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) * 1024
    raise AssertionError(f"/proc/{pid}/status has no {field}")


def _folder_bytes(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


class Held:
    """Samples what the server process holds: RSS, and bytes in its open files under ``tmp`` or ``data``."""

    def __init__(self, server: ServerProcess, tmp: Path) -> None:
        self.pid, self.tmp, self.data = server.proc.pid, tmp, server.data
        self.rss0, self.hwm0 = _vm(self.pid, "VmRSS"), _vm(self.pid, "VmHWM")
        self.files0 = self.files()
        self.rss_peak, self.files_peak = self.rss0, self.files0

    def files(self) -> int:
        total = 0
        fds = Path(f"/proc/{self.pid}/fd")
        for fd in fds.iterdir():
            try:
                target = os.readlink(fd)
                if target.startswith((str(self.tmp), str(self.data))):
                    total += os.stat(fd).st_size
            except OSError:
                continue  # closed meanwhile
        return total + _folder_bytes(self.tmp)

    def sample(self) -> None:
        self.rss_peak = max(self.rss_peak, _vm(self.pid, "VmRSS"))
        self.files_peak = max(self.files_peak, self.files())

    def grew(self) -> tuple[int, int, int]:
        """(RSS peak, RSS high-water, held files peak) growth in bytes."""
        self.sample()
        return self.rss_peak - self.rss0, _vm(self.pid, "VmHWM") - self.hwm0, self.files_peak - self.files0


def chunks(total: int, held: Held | None = None, *, block: int = MIB) -> Iterator[bytes]:
    """``total`` bytes in ``block`` pieces (httpx sends a generator chunked, with no Content-Length);
    samples ``held`` every 4 MiB, while the server receives."""
    sent = 0
    while sent < total:
        if held is not None and sent % (4 * MIB) == 0:
            held.sample()
        piece = min(block, total - sent)
        yield b"x" * piece
        sent += piece


def multipart_chunks(total: int, held: Held | None, boundary: str) -> Iterator[bytes]:
    yield (f"--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"big.clf\"\r\n"
           "Content-Type: application/octet-stream\r\n\r\n").encode()  # fmt: skip
    yield from chunks(total, held)
    yield f"\r\n--{boundary}--\r\n".encode()


@pytest.fixture(scope="module")
def limited(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[ServerProcess, Path, str]]:
    root = tmp_path_factory.mktemp("guard")
    tmp = root / "tmp"
    tmp.mkdir()
    env = {"SEMMAP_MAX_JSON_BYTES": str(JSON_LIMIT), "SEMMAP_MAX_UPLOAD_BYTES": str(UPLOAD_LIMIT), "TMPDIR": str(tmp)}
    server = ServerProcess(root / "data", env=env)
    try:
        with server.client() as c:
            sid = c.post("/api/sessions", json={"particles": 1}).json()["id"]
        yield server, tmp, sid
    finally:
        server.stop()


def _client(server: ServerProcess, *, auth: bool) -> httpx.Client:
    headers = {"Authorization": f"Bearer {TOKEN}"} if auth else {}
    return httpx.Client(base_url=server.base, headers=headers, timeout=httpx.Timeout(300, connect=30))


@pytest.mark.parametrize("route", ["log", "events"])
def test_an_anonymous_chunked_body_is_refused_before_it_is_read(limited, route: str) -> None:
    """128 MiB chunked to an upload route (multipart, spooled to disk today) and to a JSON route (read into
    memory today): 401 with require_token's message, and the server holds no more than a small bound."""
    server, tmp, sid = limited
    held = Held(server, tmp)
    boundary = "semmapguardtest"
    body = multipart_chunks(128 * MIB, held, boundary) if route == "log" else chunks(128 * MIB, held)
    ctype = f"multipart/form-data; boundary={boundary}" if route == "log" else "application/json"
    with _client(server, auth=False) as anon:
        r = anon.post(f"/api/sessions/{sid}/{route}", content=body, headers={"Content-Type": ctype})
    rss, hwm, files = held.grew()
    assert rss < SLACK and hwm < SLACK and files < SLACK, (rss, hwm, files)
    assert r.status_code == 401, r.text
    assert r.json() == {"detail": "Authorization: missing (send 'Authorization: Bearer <token>' or log in)"}
    assert r.headers["www-authenticate"] == "Bearer"
    # The server is fine after the refused upload.
    assert httpx.get(server.base + "/api/health", timeout=60).status_code == 200


def test_an_authorised_chunked_upload_past_the_limit_gets_413_and_is_not_kept(limited) -> None:
    server, tmp, sid = limited
    held = Held(server, tmp)
    boundary = "semmapguardtest"
    with _client(server, auth=True) as c:
        r = c.post(f"/api/sessions/{sid}/log", content=multipart_chunks(96 * MIB, held, boundary),
                   headers={"Content-Type": f"multipart/form-data; boundary={boundary}"})  # fmt: skip
    limit = UPLOAD_LIMIT + MIB  # the file plus its multipart framing (Settings.upload_body_limit)
    assert r.status_code == 413, r.text
    assert r.json() == {"detail": f"file: request body exceeds the upload limit of {limit} bytes"}
    _, _, files = held.grew()
    # Reading stopped at the limit: what the server spooled is bounded by it, not by the 96 MiB sent.
    assert files < limit + SLACK, files
    assert not list((server.data / "blobs").glob(".upload-*"))


def _noise_png(at_least: int) -> bytes:
    """A PNG of random RGB pixels (it does not compress) of at least ``at_least`` bytes."""
    import io

    import numpy as np
    from PIL import Image

    side = int((at_least / 3) ** 0.5) + 16
    pixels = np.random.default_rng(0).integers(0, 256, size=(side, side, 3), dtype=np.uint8)
    buf = io.BytesIO()
    Image.fromarray(pixels).save(buf, format="PNG", compress_level=0)
    assert len(buf.getvalue()) >= at_least
    return buf.getvalue()


def test_an_authorised_json_body_over_the_json_limit_gets_413_naming_the_limit(limited) -> None:
    server, _, sid = limited
    kind = "limit for requests that are not uploads (SEMMAP_MAX_JSON_BYTES)"
    big = json.dumps({"seq": 0, "events": [{"type": "odometry", "t": 0.0, "x": 0.0, "y": 0.0, "theta": 0.0}]})
    big = big[:-1] + ', "pad": "' + "x" * (JSON_LIMIT + 10) + '"}'
    with _client(server, auth=True) as c:
        sized = c.post(f"/api/sessions/{sid}/events", content=big.encode(), headers={"Content-Type": "application/json"})
        streamed = c.post(f"/api/sessions/{sid}/events", content=chunks(JSON_LIMIT + MIB),
                          headers={"Content-Type": "application/json"})  # fmt: skip
        # The same body is fine as an upload: the large limit is the upload routes' only.
        png = _noise_png(2 * JSON_LIMIT)  # a real image: the image route decodes every pixel
        image = c.post(f"/api/sessions/{sid}/images", files={"file": ("big.png", png)})
    assert sized.status_code == 413, sized.text
    assert sized.json() == {"detail": f"body: request body of {len(big)} bytes exceeds the {kind} of {JSON_LIMIT} bytes"}
    assert streamed.status_code == 413, streamed.text
    assert streamed.json() == {"detail": f"body: request body exceeds the {kind} of {JSON_LIMIT} bytes"}
    assert image.status_code == 201, image.text


def test_uploads_within_the_limit_still_work(limited, tour_records: list[dict]) -> None:
    """A log as a chunked upload (no Content-Length) and an event batch well under the limit are accepted."""
    server, _, sid = limited
    text = "\n".join(json.dumps(r) for r in tour_records[:200]) + "\n"
    boundary = "semmapguardok"

    def body() -> Iterator[bytes]:
        yield (f"--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"tour.jsonl\"\r\n"
               "Content-Type: application/octet-stream\r\n\r\n").encode()  # fmt: skip
        yield text.encode()
        yield f"\r\n--{boundary}--\r\n".encode()

    with _client(server, auth=True) as c:
        other = c.post("/api/sessions", json={"particles": 1}).json()["id"]
        log = c.post(f"/api/sessions/{sid}/log", content=body(),
                     headers={"Content-Type": f"multipart/form-data; boundary={boundary}"})  # fmt: skip
        events = c.post(f"/api/sessions/{other}/events", json={"seq": 0, "events": tour_records[:40]})
    assert log.status_code == 202, log.text
    assert events.status_code == 200, events.text


def test_the_json_limit_holds_a_full_batch_of_real_sized_scans() -> None:
    """The default JSON limit fits ``max_batch_events`` scans of 361 ranges in mm (the widest real ones here:
    mit-csail's are 2.1 kB each, 23.5 MB for 10,000 as httpx sends them), so no legal batch gets 413."""
    from server.settings import Settings

    cfg = Settings()
    rng = np.random.default_rng(0)
    scan = {"t": 1134864629.895182, "type": "scan", "angle_min": -1.5707963267948966,
            "angle_increment": 0.008726646259971648, "range_min": 0.0, "range_max": 80.0,
            "ranges": [round(float(v), 3) for v in rng.uniform(10.0, 79.0, 361)]}  # fmt: skip
    one = len(json.dumps(scan))
    batch = len(json.dumps({"seq": 0, "events": [scan]})) + (cfg.max_batch_events - 1) * (one + 2)
    assert 2100 < one and batch < cfg.max_json_bytes < cfg.upload_body_limit, (one, batch)


def test_every_route_is_guarded_or_listed_public(tmp_path: Path) -> None:
    """The guard's one list of public paths agrees with the routers: a route without the token dependency is
    listed (it is public or checks its own ticket), a listed one has no token dependency, every entry names a
    route, and the upload list is exactly the routes with multipart bodies."""
    from fastapi.params import File, Form
    from fastapi.routing import iter_route_contexts

    from server.app import create_app
    from server.deps import require_token
    from server.guard import PUBLIC, UPLOADS
    from server.settings import Settings

    def calls(dependant) -> Iterator[object]:  # type: ignore[no-untyped-def]
        for sub in dependant.dependencies:
            yield sub.call
            yield from calls(sub)

    app = create_app(settings=Settings(data_dir=tmp_path / "data", token=TOKEN))
    seen: set[tuple[str, str]] = set()
    uploads: set[tuple[str, str]] = set()
    problems = []
    for rc in iter_route_contexts(app.routes):
        methods = sorted(rc.methods or ()) or ["WS"]
        dependant = getattr(rc, "dependant", None)
        secured = dependant is not None and require_token in set(calls(dependant))
        for m in methods:
            if m == "HEAD":
                continue
            key = (m, rc.path)
            seen.add(key)
            if secured and key in PUBLIC:
                problems.append(f"{m} {rc.path}: listed public but requires the token")
            if not secured and key not in PUBLIC:
                problems.append(f"{m} {rc.path}: no token dependency and not listed public")
            if dependant is not None and any(isinstance(f.field_info, (File, Form)) for f in dependant.body_params):
                uploads.add(key)
    problems += [f"{m} {p}: listed public, no such route" for m, p in sorted(PUBLIC - seen)]
    assert not problems, problems
    assert uploads == UPLOADS
