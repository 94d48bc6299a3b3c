"""The FastAPI application factory; the lifespan owns the store, sessions, jobs and viewers."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse

import mapping
from server import errors
from server.auth import TicketSigner, load_or_create_token
from server.jobs import JobManager, JobRunner, LocalJobRunner
from server.log_replay import make_log_job
from server.registry import SessionRegistry
from server.routes import auth, health, jobs, session_views, sessions, tours, web
from server.settings import Settings
from server.store import Store


def create_app(
    *, data_dir: str | Path | None = None, settings: Settings | None = None, runner: JobRunner | None = None
) -> FastAPI:
    """Build the app; ``data_dir`` holds the database, uploaded blobs and the token."""
    cfg = settings or Settings.from_env(data_dir=Path(data_dir) if data_dir is not None else None)
    # The token is settled before serving, so it is printed once at start, not at the first request.
    token = load_or_create_token(cfg.data_dir, cfg.token)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        store = Store(cfg.db_path, cfg.blob_dir)
        registry = SessionRegistry(store)
        manager = JobManager(store, runner or LocalJobRunner(cfg.job_workers))
        manager.register("log", make_log_job(registry))
        app.state.store, app.state.registry, app.state.jobs = store, registry, manager
        app.state.viewers = None
        if cfg.viewer:
            from server.viewer import ViewerPool

            app.state.viewers = ViewerPool(registry, host=cfg.viewer_host)
        manager.resume()
        try:
            yield
        finally:
            manager.shutdown()
            if app.state.viewers is not None:
                app.state.viewers.close()
            registry.close()
            store.close()

    app = FastAPI(
        title="semmap",
        version=mapping.__version__,
        lifespan=lifespan,
        description="Semantic mapping sessions (Hemachandra et al., ICRA 2014). Errors are always "
        '`{"detail": "<one string naming the field, file or line>"}`, validation errors included.',
    )
    app.state.settings = cfg
    app.state.token = token
    app.state.signer = TicketSigner(token, lifetime=cfg.ticket_seconds)
    app.state.data_dir = cfg.data_dir

    @app.middleware("http")
    async def upload_limit(request: Request, call_next):  # type: ignore[no-untyped-def]
        # Refuse oversized bodies before the multipart parser spools them to disk.
        length = request.headers.get("content-length")
        if length is not None and length.isdigit() and int(length) > cfg.max_upload_bytes + (1 << 20):
            return JSONResponse(
                {"detail": f"file: request body of {length} bytes exceeds the upload limit of {cfg.max_upload_bytes}"},
                status_code=413,
            )
        return await call_next(request)

    errors.install(app)
    for module in (health, auth, sessions, session_views, tours, jobs, web):
        app.include_router(module.router)
    if cfg.viewer:
        from server.routes import viewer

        app.include_router(viewer.router)
    return app
