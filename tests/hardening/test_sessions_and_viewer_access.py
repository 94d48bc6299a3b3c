"""Issue 16 finding 7: logins revocable, viewer sockets same-origin, tickets parsed strictly, data owner-only,
viser on loopback only (its isolation: test_viewer_isolation.py). A real ``semmap serve`` on loopback for each."""

from __future__ import annotations

import asyncio
import stat
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import viser
import websockets
from pydantic import ValidationError

from tests.server.service_helpers import TOKEN, ServerProcess, post_tour


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    s = ServerProcess(tmp_path_factory.mktemp("access") / "data")
    try:
        yield s
    finally:
        s.stop()


def _login(server: ServerProcess) -> dict[str, str]:
    """The cookie ``POST /api/login`` sets (its one cookie, whatever its name)."""
    r = httpx.post(server.base + "/api/login", json={"token": TOKEN}, timeout=60)
    assert r.status_code == 204, r.text
    assert len(r.cookies) == 1 and "httponly" in r.headers["set-cookie"].lower()
    return dict(r.cookies)


def test_the_login_cookie_is_a_session_that_logout_revokes(server: ServerProcess) -> None:
    jar = _login(server)
    assert httpx.get(server.base + "/api/sessions", cookies=jar, timeout=60).status_code == 200
    other = _login(server)  # a second browser's login lives on
    out = httpx.post(server.base + "/api/logout", cookies=jar, timeout=60)
    assert out.status_code == 204
    # The same cookie value sent again (a copy kept by whoever saw it) no longer works.
    again = httpx.get(server.base + "/api/sessions", cookies=jar, timeout=60)
    assert again.status_code == 401, again.text
    assert again.json()["detail"].startswith("Authorization: login expired or logged out")
    assert again.headers["www-authenticate"] == "Bearer"
    assert httpx.get(server.base + "/api/sessions", cookies=other, timeout=60).status_code == 200
    # The cookie is not the master token, and the token as a cookie is no login; the bearer token keeps working.
    ((name, value),) = other.items()
    assert TOKEN not in value and len(value) >= 32
    assert httpx.get(server.base + "/api/sessions", cookies={name: TOKEN}, timeout=60).status_code == 401
    assert server.client().get("/api/sessions").status_code == 200


def test_a_login_survives_a_restart_and_a_logout_stays_logged_out(tmp_path: Path) -> None:
    first = ServerProcess(tmp_path / "data")
    try:
        kept, dropped = _login(first), _login(first)
        assert httpx.post(first.base + "/api/logout", cookies=dropped, timeout=60).status_code == 204
    finally:
        first.stop()
    second = ServerProcess(tmp_path / "data")
    try:
        assert httpx.get(second.base + "/api/sessions", cookies=kept, timeout=60).status_code == 200
        assert httpx.get(second.base + "/api/sessions", cookies=dropped, timeout=60).status_code == 401
    finally:
        second.stop()


MALFORMED = [
    "9" * 5000 + ".AAAAAAAAAAAAAAAAAAAAAAAA",  # int() refuses more than 4,300 digits
    "\u00b2.AAAAAAAAAAAAAAAAAAAAAAAA",  # "²".isdigit() is True, int("²") raises
    "\u0661\u0662\u0663.AAAAAAAAAAAAAAAAAAAAAAAA",  # Arabic-Indic digits
    "1893456000.\u00e9\u00e9\u00e9\u00e9\u00e9\u00e9\u00e9\u00e9\u00e9\u00e9\u00e9\u00e9\u00e9\u00e9\u00e9\u00e9\u00e9\u00e9",  # non-ASCII mac
    "1893456000.",
    ".AAAAAAAAAAAAAAAAAAAAAAAA",
    "",
    "nodot",
    "1893456000.AAAA.AAAA",
]


@pytest.mark.parametrize("ticket", MALFORMED, ids=range(len(MALFORMED)))
def test_malformed_tickets_get_401_not_500(server: ServerProcess, ticket: str) -> None:
    with server.client() as c:
        sid = c.post("/api/sessions", json={"particles": 1}).json()["id"]
    anon = httpx.Client(base_url=server.base, timeout=60)
    for url in ("/api/jobs/some-job/events", f"/viewer/{sid}/"):
        r = anon.get(url, params={"ticket": ticket})
        assert r.status_code == 401, (url, r.status_code, r.text)
        assert r.json()["detail"].startswith("ticket: "), r.text


def test_the_viewer_socket_refuses_a_cross_origin_handshake(server: ServerProcess, tour_records: list[dict]) -> None:
    c = server.client()
    sid = c.post("/api/sessions", json={"particles": 1}).json()["id"]
    post_tour(c, sid, tour_records[:80])
    url = c.get(f"/api/sessions/{sid}/viewer").json()["url"]
    ticket = url.split("ticket=", 1)[1]
    socket = f"ws://127.0.0.1:{server.port}/viewer/{sid}"
    proto = [f"viser-v{viser.__version__}"]

    async def first_message(origin: str | None) -> int:
        headers = {"Cookie": f"semmap_viewer={ticket}"}
        async with websockets.connect(socket, subprotocols=proto, additional_headers=headers, origin=origin,  # type: ignore[arg-type]
                                      max_size=None, open_timeout=60) as ws:  # fmt: skip
            return len(await asyncio.wait_for(ws.recv(), timeout=60))

    for evil in ("http://evil.example", f"http://localhost.evil.example:{server.port}", "null"):
        with pytest.raises(websockets.exceptions.InvalidStatus) as refused:
            asyncio.run(first_message(evil))
        assert refused.value.response.status_code == 403, evil
    # Every socket of the server is checked before its route runs (the community-job viewer's too).

    async def job_socket() -> None:
        async with websockets.connect(f"ws://127.0.0.1:{server.port}/api/jobs/any-job/viewer", subprotocols=proto,  # type: ignore[arg-type]
                                      origin="http://evil.example", open_timeout=60):  # fmt: skip
            pass

    with pytest.raises(websockets.exceptions.InvalidStatus) as refused:
        asyncio.run(job_socket())
    assert refused.value.response.status_code == 403
    # The page's own origin, and a client that sends none (not a browser), are served.
    assert asyncio.run(first_message(f"http://127.0.0.1:{server.port}")) > 1000
    assert asyncio.run(first_message(None)) > 1000


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def _tiny_png() -> bytes:
    """A real 4×4 PNG (the image route decodes what it stores)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (4, 4), (200, 10, 10)).save(buf, format="PNG")
    return buf.getvalue()


def test_the_database_and_blobs_are_owner_only(tmp_path: Path) -> None:
    data = tmp_path / "data"  # created by the server
    s = ServerProcess(data)
    try:
        with s.client() as c:
            sid = c.post("/api/sessions", json={"particles": 1}).json()["id"]
            png = _tiny_png()
            name = c.post(f"/api/sessions/{sid}/images", files={"file": ("a.png", png)}).json()["file"]
        files = {p.name: _mode(p) for p in data.iterdir() if p.is_file() and p.name.startswith("semmap.sqlite3")}
        assert "semmap.sqlite3" in files and "semmap.sqlite3-wal" in files
        assert all(m == 0o600 for m in files.values()), {k: oct(v) for k, v in files.items()}
        assert _mode(data / "blobs" / name) == 0o600
        assert _mode(data / "blobs") == 0o700 and _mode(data) == 0o700
    finally:
        s.stop()


def test_viser_cannot_be_moved_off_loopback() -> None:
    """viser has no authentication hook (docs/reliability.md): its servers bind loopback (inside the viewer host's
    own network namespace: tests/hardening/test_viewer_isolation.py), and the setting that chooses the address
    refuses anything else."""
    from server.settings import Settings

    for host in ("0.0.0.0", "::", "192.168.1.10", "example.com"):
        with pytest.raises(ValidationError, match=f"viewer_host: {host!r} is not a loopback address"):
            Settings(viewer_host=host)
    assert Settings(viewer_host="::1").viewer_host == "::1"
