"""Dependencies of the routes, as ``Annotated`` aliases (the full-stack template's ``deps.py``).

They are ``async`` on purpose: FastAPI runs a plain ``def`` dependency in its thread pool, one
hop per dependency per request, which costs milliseconds when mapper threads hold the GIL.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Mapping
from typing import Annotated, Any

from fastapi import Depends, HTTPException, Path, Request
from starlette.requests import HTTPConnection

from server.auth import COOKIE_NAME, TicketSigner, tokens_equal
from server.jobs import JobManager
from server.live_session import LiveSession
from server.registry import SessionRegistry, SessionsBusy
from server.settings import Settings
from server.store import Store


def _state(request: Request, name: str):  # type: ignore[no-untyped-def]
    return getattr(request.app.state, name)


async def get_settings(request: Request) -> Settings:
    return _state(request, "settings")


async def get_store(request: Request) -> Store:
    return _state(request, "store")


async def get_registry(request: Request) -> SessionRegistry:
    return _state(request, "registry")


async def get_jobs(request: Request) -> JobManager:
    return _state(request, "jobs")


async def get_signer(request: Request) -> TicketSigner:
    return _state(request, "signer")


SettingsDep = Annotated[Settings, Depends(get_settings)]
StoreDep = Annotated[Store, Depends(get_store)]
RegistryDep = Annotated[SessionRegistry, Depends(get_registry)]
JobsDep = Annotated[JobManager, Depends(get_jobs)]
SignerDep = Annotated[TicketSigner, Depends(get_signer)]


def bearer(conn: HTTPConnection) -> str | None:
    """The ``Authorization: Bearer`` value, if any."""
    scheme, _, value = conn.headers.get("authorization", "").partition(" ")
    return value.strip() if scheme.lower() == "bearer" and value.strip() else None


def login_cookie_valid(app: Any, cookies: Mapping[str, str]) -> bool:
    """The login cookie names a live login session (:class:`server.auth.LoginSessions`)."""
    logins = getattr(app.state, "logins", None)
    return logins is not None and logins.valid(cookies.get(COOKIE_NAME))


def auth_problem(conn: HTTPConnection) -> str | None:
    """None when the bearer token or the login cookie authorises ``conn``, else the 401 message (the ASGI
    guard and :func:`require_token` answer with the same one)."""
    given = bearer(conn)
    if given is not None:
        return None if tokens_equal(given, conn.app.state.token) else "Authorization: wrong token"
    if login_cookie_valid(conn.app, conn.cookies):
        return None
    if conn.cookies.get(COOKIE_NAME):
        return "Authorization: login expired or logged out (log in again, or send 'Authorization: Bearer <token>')"
    return "Authorization: missing (send 'Authorization: Bearer <token>' or log in)"


#: The header every 401 of a missing or wrong token carries.
WWW_AUTHENTICATE = {"WWW-Authenticate": "Bearer"}


def is_authorized(request: HTTPConnection) -> bool:
    return auth_problem(request) is None


async def require_token(request: Request) -> None:
    """Bearer header or login cookie; 401 otherwise (the ASGI guard refused such a request already: this
    dependency is the second line, and what marks the route as secured in OpenAPI)."""
    problem = auth_problem(request)
    if problem is not None:
        raise HTTPException(401, problem, headers=WWW_AUTHENTICATE)


Authorized = Depends(require_token)


async def get_live_session(
    registry: RegistryDep, session_id: Annotated[str, Path(description="session id")]
) -> AsyncIterator[LiveSession]:
    """The session, loaded (a replay, in a worker thread) if it is not, and held in use for the request so it is
    not unloaded meanwhile."""
    try:
        live = registry.acquire(session_id, load=False) or await asyncio.to_thread(registry.acquire, session_id)
    except SessionsBusy as exc:
        raise HTTPException(503, str(exc), headers={"Retry-After": "10"}) from None
    if live is None:
        raise HTTPException(404, f"session_id: no session {session_id!r}")
    try:
        yield live
    finally:
        registry.release(live)


LiveSessionDep = Annotated[LiveSession, Depends(get_live_session)]
