"""The ASGI guard: authentication, body limits and the websocket ``Origin`` check, before any route runs.

FastAPI reads a request's body (parses JSON, spools multipart files to disk) before the route's
dependencies run, so the token dependency alone lets an anonymous client make the server hold a
whole upload before its 401. The guard answers first, from the scope alone:

- **authentication**: every path is protected except the :data:`PUBLIC` ones, which are public or
  check their own ticket; a protected request without the token or a live login cookie gets the
  same 401 as :func:`server.deps.require_token`, before a byte of its body is read;
- **body limits**: the :data:`UPLOADS` routes take ``Settings.upload_body_limit``, every other
  route ``Settings.max_json_bytes``; a ``Content-Length`` over the limit is refused at once, and the
  bytes of every body (chunked ones too, which carry no length) are counted as the app reads them,
  413 as soon as they pass the limit;
- **websockets**: a handshake whose ``Origin`` is not this server's own host is refused (403) for
  every socket; the viewer sockets check their ticket cookie themselves.

Plain ASGI, not ``BaseHTTPMiddleware`` (which costs milliseconds per request with a body).
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from urllib.parse import urlsplit

from starlette.requests import HTTPConnection
from starlette.responses import JSONResponse
from starlette.routing import compile_path
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from server.deps import WWW_AUTHENTICATE, auth_problem
from server.settings import Settings

#: (method, path template) of the routes that need no token: public pages and documents, login/logout,
#: and the ticketed URLs a browser cannot add a header to (each checks its ticket or cookie itself).
#: ``WS`` stands for a websocket route. Everything else needs the token. A test keeps this in step
#: with the routers (``tests/hardening/test_guard.py``).
PUBLIC: frozenset[tuple[str, str]] = frozenset({
    ("GET", "/"),
    ("GET", "/static/{name}"),
    ("GET", "/api/health"),
    ("POST", "/api/login"),
    ("POST", "/api/logout"),
    ("GET", "/openapi.json"),
    ("GET", "/docs"),
    ("GET", "/docs/oauth2-redirect"),
    ("GET", "/redoc"),
    ("GET", "/api/jobs/{job_id}/events"),
    ("GET", "/viewer/{session_id}/"),
    ("GET", "/api/jobs/{job_id}/viewer/"),
    ("WS", "/viewer/{session_id}"),
    ("WS", "/viewer/{session_id}/"),
    ("WS", "/api/jobs/{job_id}/viewer"),
    ("WS", "/api/jobs/{job_id}/viewer/"),
})  # fmt: skip

#: (method, path template) of the multipart upload routes: the only ones given the large body limit.
UPLOADS: frozenset[tuple[str, str]] = frozenset({
    ("POST", "/api/sessions/{session_id}/log"),
    ("POST", "/api/sessions/{session_id}/images"),
    ("POST", "/api/sessions/import"),
    ("POST", "/api/jobs/communities"),
    ("POST", "/api/jobs/{job_id}/localise"),
})  # fmt: skip


def _compiled(entries: Iterable[tuple[str, str]]) -> list[tuple[str, re.Pattern[str]]]:
    return [(method, compile_path(path)[0]) for method, path in entries]


def _matches(table: list[tuple[str, re.Pattern[str]]], method: str, path: str) -> bool:
    # HEAD is answered by every GET route.
    methods = {method, "GET"} if method == "HEAD" else {method}
    return any(m in methods and rx.match(path) for m, rx in table)


class _BodyTooLarge(Exception):
    """Raised into the app when the body passes its limit, after the guard has answered 413."""


class Guard:
    """The ASGI middleware described in the module docstring; ``settings`` give the limits."""

    def __init__(self, app: ASGIApp, *, settings: Settings) -> None:
        self.app = app
        self.json_limit = settings.max_json_bytes
        self.upload_limit = settings.upload_body_limit
        self._public = _compiled(PUBLIC)
        self._uploads = _compiled(UPLOADS)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "websocket":
            await self._websocket(scope, receive, send)
        elif scope["type"] == "http":
            await self._http(scope, receive, send)
        else:
            await self.app(scope, receive, send)

    async def _websocket(self, scope: Scope, receive: Receive, send: Send) -> None:
        conn = HTTPConnection(scope)
        origin = conn.headers.get("origin")
        if origin is not None and not _same_host(origin, conn.headers.get("host", "")):
            # Closing before accepting refuses the handshake with 403.
            await send({"type": "websocket.close", "code": 4403, "reason": f"Origin: {origin!r} is not this server"})
            return
        if not _matches(self._public, "WS", scope["path"]) and auth_problem(conn) is not None:
            await send({"type": "websocket.close", "code": 4401})
            return
        await self.app(scope, receive, send)

    async def _http(self, scope: Scope, receive: Receive, send: Send) -> None:
        method, path = scope["method"], scope["path"]
        if not _matches(self._public, method, path):
            problem = auth_problem(HTTPConnection(scope))
            if problem is not None:
                await JSONResponse({"detail": problem}, 401, headers=WWW_AUTHENTICATE)(scope, receive, send)
                return
        upload = _matches(self._uploads, method, path)
        limit = self.upload_limit if upload else self.json_limit
        what = "file: request body" if upload else "body: request body"
        kind = "upload limit" if upload else "limit for requests that are not uploads (SEMMAP_MAX_JSON_BYTES)"
        length = _content_length(scope)
        if length is not None and length > limit:
            detail = f"{what} of {length} bytes exceeds the {kind} of {limit} bytes"
            await JSONResponse({"detail": detail}, 413)(scope, receive, send)
            return
        await _LimitedBody(self.app, limit, f"{what} exceeds the {kind} of {limit} bytes")(scope, receive, send)


class _LimitedBody:
    """One request whose body is counted as the app reads it: past ``limit`` bytes the client gets 413,
    the app's read raises and whatever it answers after that is dropped."""

    def __init__(self, app: ASGIApp, limit: int, detail: str) -> None:
        self.app, self.limit, self.detail = app, limit, detail
        self.received = 0
        self.started = False  # the response has begun (the app's or ours)
        self.refused = False  # we answered 413

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        async def counted() -> Message:
            message = await receive()
            if message["type"] == "http.request":
                self.received += len(message.get("body", b""))
                if self.received > self.limit:
                    if not self.started:
                        self.refused = True
                        await JSONResponse({"detail": self.detail}, 413)(scope, receive, send)
                    raise _BodyTooLarge(self.detail)
            return message

        async def guarded(message: Message) -> None:
            if self.refused:
                return
            if message["type"] == "http.response.start":
                self.started = True
            await send(message)

        try:
            await self.app(scope, counted, guarded)
        except Exception:
            # The app's read failed because we refused the body (FastAPI turns it into a 400 it tries to send,
            # dropped above, or lets it propagate): the 413 is the answer.
            if not self.refused:
                raise


def _content_length(scope: Scope) -> int | None:
    for key, value in scope.get("headers", ()):
        if key == b"content-length":
            return int(value) if value.isdigit() and len(value) < 20 else None
    return None


def _same_host(origin: str, host: str) -> bool:
    """``Origin``'s host and port are the ``Host`` the client connected to (scheme aside: a TLS proxy in front)."""
    try:
        netloc = urlsplit(origin).netloc
    except ValueError:
        return False
    return bool(netloc) and netloc.lower() == host.lower()

