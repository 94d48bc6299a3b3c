"""The FastAPI application factory."""

from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI

import mapping


def create_app(*, data_dir: str | Path = ".semmap-data") -> FastAPI:
    """Build the app; ``data_dir`` holds the database, uploaded blobs and the token."""
    app = FastAPI(title="semmap", version=mapping.__version__)
    app.state.data_dir = Path(data_dir)

    @app.get("/api/health", tags=["health"])
    def health() -> dict[str, str]:
        return {"status": "ok", "version": mapping.__version__}

    return app
