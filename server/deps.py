"""Dependencies of the routes, as ``Annotated`` aliases (the full-stack template's ``deps.py``).

They are ``async`` on purpose: FastAPI runs a plain ``def`` dependency in its thread pool, one
hop per dependency per request, which costs milliseconds when mapper threads hold the GIL.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import Depends, HTTPException, Path, Request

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


def bearer_or_cookie(request: Request) -> str | None:
    header = request.headers.get("authorization", "")
    scheme, _, value = header.partition(" ")
    if scheme.lower() == "bearer" and value:
        return value.strip()
    return request.cookies.get(COOKIE_NAME)


def is_authorized(request: Request) -> bool:
    return tokens_equal(bearer_or_cookie(request), request.app.state.token)


async def require_token(request: Request) -> None:
    """Bearer header or login cookie; 401 otherwise."""
    if not is_authorized(request):
        given = bearer_or_cookie(request)
        why = "wrong token" if given else "missing (send 'Authorization: Bearer <token>' or log in)"
        raise HTTPException(401, f"Authorization: {why}", headers={"WWW-Authenticate": "Bearer"})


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
