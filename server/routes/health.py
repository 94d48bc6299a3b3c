"""``/api/health``: liveness and version (no auth)."""

from __future__ import annotations

from fastapi import APIRouter, Request

import mapping

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health")
def health(request: Request) -> dict[str, str]:
    """``viewer_isolation``: ``namespace`` (the viser servers are reachable through the proxy only), ``loopback``
    (also by any local user: no user namespaces here, or the setting says so) or ``off`` (no viewers)."""
    host = getattr(request.app.state, "viewer_host", None)
    isolation = "off" if host is None else host.isolation
    return {"status": "ok", "version": mapping.__version__, "viewer_isolation": isolation}
