"""``/api/login`` (the page's HttpOnly session cookie), ``/api/logout`` and ``/api/tickets``."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Request, Response

from server.auth import COOKIE_NAME, tokens_equal
from server.deps import Authorized, SignerDep
from server.models import LoginIn, TicketIn, TicketOut

router = APIRouter(prefix="/api", tags=["auth"])


@router.post("/login", status_code=204)
def login(body: LoginIn, request: Request) -> Response:
    """Exchange the token for a login cookie: a random session id the server keeps (never the token)."""
    if not tokens_equal(body.token, request.app.state.token):
        raise HTTPException(401, "token: wrong token")
    logins = request.app.state.logins
    response = Response(status_code=204)
    response.set_cookie(COOKIE_NAME, logins.create(), max_age=int(logins.lifetime), httponly=True,
                        samesite="strict", path="/")  # fmt: skip
    return response


@router.post("/logout", status_code=204)
def logout(request: Request) -> Response:
    """End the login session of the cookie sent: it no longer authorises anything (the token still does)."""
    request.app.state.logins.revoke(request.cookies.get(COOKIE_NAME))
    response = Response(status_code=204)
    response.delete_cookie(COOKIE_NAME, path="/", httponly=True, samesite="strict")
    return response


@router.post("/tickets", response_model=TicketOut, dependencies=[Authorized])
def issue_ticket(body: TicketIn, signer: SignerDep) -> TicketOut:
    """A short-lived signed ticket for one URL scope (``job:<id>``, ``viewer:<session id>``)."""
    kind, _, ident = body.scope.partition(":")
    if kind not in ("job", "viewer") or not ident:
        raise HTTPException(422, "scope: must be 'job:<id>' or 'viewer:<session id>'")
    ticket, expires = signer.issue(body.scope)
    return TicketOut(ticket=ticket, expires=expires)
