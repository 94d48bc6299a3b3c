"""``/api/health``: liveness and version (no auth)."""

from __future__ import annotations

from fastapi import APIRouter

import mapping

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health")
def health() -> dict[str, str]:
    return {"status": "ok", "version": mapping.__version__}
