"""The live viewer: ``GET /api/sessions/{id}/viewer`` and the authenticated proxy at ``/viewer/{id}/``.

viser serves its client and websocket on one port per session, with no auth of its own, inside the
viewer host's own network namespace (:mod:`server.viewer_host`). The browser reaches it only through
this proxy, which connects over a socket the host hands it: the page URL carries a signed ticket,
which the proxy turns into a cookie scoped to ``/viewer/{id}/`` — the viser client derives its
websocket URL from the page's path (dropping the query), and a websocket handshake sends
cookies but no custom headers.
"""

from __future__ import annotations

import asyncio
from importlib import resources
from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, Request, WebSocket
from fastapi.responses import HTMLResponse
import numpy as np
from pydantic import BaseModel, Field
from starlette.websockets import WebSocketDisconnect

from server.deps import Authorized, LiveSessionDep, SignerDep, login_cookie_valid
from server.viewer_host import HostedViewer
from server.viewer_peer import HostGone

router = APIRouter(tags=["viewer"])
VIEWER_COOKIE = "semmap_viewer"


class ViewerOut(BaseModel):
    url: str
    port: int = Field(description="the viser server's port on the viewer host's loopback (its own network namespace "
                      "unless /api/health says viewer_isolation: loopback); reached through the proxy")
    expires: int = Field(description="Unix time the ticket in url expires")
    updates: int = Field(description="redraws so far")
    lag_ms_p50: float | None = Field(description="median ms from a burst of records applied to its redraw queued")
    lag_ms_p99: float | None
    ingest_lag_ms_p50: float | None = Field(description="median ms from a record stored to its redraw queued")
    ingest_lag_ms_p99: float | None


def _pct(values: list[float], q: float) -> float | None:
    return round(float(np.percentile(np.asarray(values) * 1000.0, q)), 3) if values else None


@router.get("/api/sessions/{session_id}/viewer", response_model=ViewerOut, dependencies=[Authorized])
def get_viewer(live: LiveSessionDep, request: Request, signer: SignerDep) -> ViewerOut:
    """Start (or find) the session's viser viewer; ``url`` opens it through the proxy with a signed ticket."""
    viewer = request.app.state.viewers.get(live)
    ticket, expires = signer.issue(f"viewer:{live.row.id}")
    stats = viewer.stats()
    lags, ingest = list(stats["lags"]), list(stats["ingest_lags"])
    return ViewerOut(
        url=f"/viewer/{live.row.id}/?ticket={ticket}", port=viewer.port, expires=expires, updates=stats["updates"],
        lag_ms_p50=_pct(lags, 50), lag_ms_p99=_pct(lags, 99),
        ingest_lag_ms_p50=_pct(ingest, 50), ingest_lag_ms_p99=_pct(ingest, 99),
    )  # fmt: skip


def _viewer_allowed(app, session_id: str, ticket: str | None, cookies: dict[str, str]) -> str | None:  # type: ignore[no-untyped-def]
    """None when allowed, else why not."""
    if login_cookie_valid(app, cookies):
        return None
    for candidate in (ticket, cookies.get(VIEWER_COOKIE)):
        if candidate and app.state.signer.check(candidate, f"viewer:{session_id}") is None:
            return None
    return "ticket: missing, expired or not for this viewer"


@router.get("/viewer/{session_id}/", response_class=HTMLResponse, include_in_schema=False)
def viewer_page(session_id: str, request: Request, ticket: Annotated[str | None, Query()] = None) -> HTMLResponse:
    problem = _viewer_allowed(request.app, session_id, ticket, dict(request.cookies))
    if problem:
        raise HTTPException(401, problem)
    viewers = request.app.state.viewers
    live = request.app.state.registry.get(session_id)
    if live is None:
        raise HTTPException(404, f"session_id: no session {session_id!r}")
    viewers.get(live)
    return viser_client_page(ticket, cookie=VIEWER_COOKIE, socket_path=f"/viewer/{session_id}")


def viser_client_page(ticket: str | None, *, cookie: str, socket_path: str) -> HTMLResponse:
    """viser's browser client; a ticket from the URL is kept as an HttpOnly cookie scoped to ``socket_path``,
    the page's path without the slash, where the client opens its websocket (shared by the session and the
    community-job viewers)."""
    response = HTMLResponse(resources.files("viser").joinpath("client/build/index.html").read_text())
    if ticket:
        response.set_cookie(cookie, ticket, httponly=True, samesite="strict", path=socket_path)
    return response


@router.websocket("/viewer/{session_id}")
@router.websocket("/viewer/{session_id}/")
async def viewer_socket(websocket: WebSocket, session_id: str) -> None:
    problem = _viewer_allowed(websocket.app, session_id, None, dict(websocket.cookies))
    viewer = websocket.app.state.viewers.existing(session_id)
    if problem or viewer is None:
        await websocket.close(code=4401 if problem else 4404)
        return
    await relay_to_viser(websocket, viewer)


async def relay_to_viser(websocket: WebSocket, viewer: HostedViewer) -> None:
    """Accept ``websocket`` with the viser subprotocol and relay both ways to ``viewer``'s viser server, over a
    connection the viewer host opens inside its namespace (code 4404 when the host has no such viewer any more)."""
    import websockets

    try:
        sock = await asyncio.to_thread(viewer.connect)
    except (HostGone, OSError):
        await websocket.close(code=4404)
        return
    protocols = list(websocket.scope.get("subprotocols", []))
    async with websockets.connect(
        "ws://127.0.0.1/", sock=sock, subprotocols=protocols or None, max_size=None, compression=None,  # type: ignore[arg-type]
    ) as upstream:  # fmt: skip
        await websocket.accept(subprotocol=upstream.subprotocol)

        async def down() -> None:
            async for message in upstream:
                if isinstance(message, bytes):
                    await websocket.send_bytes(message)
                else:
                    await websocket.send_text(message)

        async def up() -> None:
            while True:
                msg = await websocket.receive()
                if msg["type"] == "websocket.disconnect":
                    return
                data = msg.get("bytes")
                await upstream.send(data if data is not None else msg.get("text", ""))

        tasks = [asyncio.create_task(down()), asyncio.create_task(up())]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        except WebSocketDisconnect:
            pass
        finally:
            for t in tasks:
                t.cancel()
