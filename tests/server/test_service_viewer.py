"""The live viser viewer: started per session on loopback, reached through the ticketed proxy, updated as nodes arrive."""

from __future__ import annotations

import asyncio

import httpx
import msgspec
import numpy as np
import viser
import websockets
from service_helpers import post_tour
from viewer_helpers import CAMERA, viser_client, wait_for


def test_viewer_proxy_needs_a_ticket_and_streams_the_scene(server, tour_records) -> None:
    c = server.client()
    sid = c.post("/api/sessions", json={"particles": 2}).json()["id"]
    post_tour(c, sid, tour_records[:300])
    v = c.get(f"/api/sessions/{sid}/viewer").json()
    assert v["url"].startswith(f"/viewer/{sid}/?ticket=")
    anon = httpx.Client(base_url=server.base)
    assert anon.get(f"/viewer/{sid}/").status_code == 401
    page = anon.get(v["url"])
    assert page.status_code == 200 and "<html" in page.text.lower()
    cookie = page.headers["set-cookie"]
    assert f"Path=/viewer/{sid};" in cookie and "httponly" in cookie.lower()
    ticket = v["url"].split("ticket=", 1)[1]

    async def receive() -> tuple[str | None, int]:
        url = f"ws://127.0.0.1:{server.port}/viewer/{sid}"  # where the viser client connects
        proto = [f"viser-v{viser.__version__}"]
        headers = {"Cookie": f"semmap_viewer={ticket}"}
        async with websockets.connect(url, subprotocols=proto, additional_headers=headers, max_size=None) as ws:  # type: ignore[arg-type]
            # The scene is drawn per client once the client reports its camera (as a browser does on load).
            await ws.send(msgspec.msgpack.encode(CAMERA))
            got = 0
            for _ in range(200):  # bounded: a few windows (zstd-compressed) hold the GUI and the scene
                got += len(await asyncio.wait_for(ws.recv(), timeout=60))
                if got > 4000:
                    break
            return ws.subprotocol, got

    protocol, size = asyncio.run(receive())
    assert protocol == f"viser-v{viser.__version__}" and size > 4000
    async def refused() -> None:
        url = f"ws://127.0.0.1:{server.port}/viewer/{sid}/"
        async with websockets.connect(url, subprotocols=[f"viser-v{viser.__version__}"]) as ws:  # type: ignore[arg-type]
            await ws.recv()

    try:
        asyncio.run(refused())
        raise AssertionError("a websocket without the ticket cookie was served")
    except websockets.exceptions.ConnectionClosed as exc:
        assert exc.rcvd is not None and exc.rcvd.code == 4401
    except websockets.exceptions.InvalidStatus:
        pass


def test_scene_follows_the_mapper_in_float32(tmp_path, tour_records) -> None:
    """In-process: after a burst is applied the adapter draws every node at float32, coloured by region,
    into the shared scene; a client that switches particle or time gets a scene of its own."""
    from mapping.events import event_from_record
    from server.live_session import LiveSession
    from server.store import Record, SessionRow, Store
    from server.viewer import SessionViewer, region_colour

    store = Store(tmp_path / "db.sqlite3", tmp_path / "blobs")
    row = SessionRow("s1", "", 0.0, 2, 0, True)
    store.add_session(row)
    live = LiveSession(row, store)
    viewer = SessionViewer(live)
    try:
        with viser_client(viewer.port):
            view = wait_for(lambda: next(iter(viewer.views.values()), None), "a client view")
            shared = viewer.shared.handles
            bodies = [Record.of(event_from_record(r)) for r in tour_records[:400]]  # type: ignore[union-attr]
            with live.append_lock:
                live.append(bodies)
            live.wait()
            mapper = live.host._core.mapper  # noqa: SLF001 (the in-process host of this test)
            n = len(mapper.nodes)
            ml = mapper.ml_particle()
            regions = [ml.topology.region_of[i] for i in range(n)]
            # The redraw after the last burst runs right after it is applied (bounded poll, no timing assert).
            wait_for(lambda: len(shared["/nodes"].points) == n and viewer.lags, "the last burst drawn")
            handle = shared["/nodes"]
            pts = np.asarray(handle.points)
            assert pts.dtype == np.float32 and pts.shape == (n, 3)
            np.testing.assert_allclose(pts[:, :2], ml.est[:n, :2], atol=1e-5)
            expected = (np.array([region_colour(r) for r in regions]) * 255).round()
            assert np.abs(np.asarray(handle.colors, dtype=float) - expected).max() <= 1
            assert viewer.lags and viewer.ingest_lags  # measured here, reported by benchmarks/service/load.py
            # The particle switch redraws another particle; the time slider replays an earlier state.
            view.follow.value = False
            view.particle.value = "1"
            view.time.value = 5
            other = mapper.particles[1]
            pts = np.asarray(view.painter.handles["/nodes"].points)  # this client's own scene
            np.testing.assert_allclose(pts[:, :2], other.est[:5, :2], atol=1e-5)
    finally:
        viewer.close()
        live.stop()
        store.close()
