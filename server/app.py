"""The FastAPI application factory; the lifespan owns the store, sessions, jobs and viewers."""

from __future__ import annotations

from collections.abc import AsyncIterator
import sys
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI

import mapping
from server import errors
from server.auth import LoginSessions, TicketSigner, load_or_create_token
from server.communities_job import make_communities_job
from server.guard import Guard
from server.jobs import JobManager, JobRunner, LocalJobRunner
from server.log_replay import make_log_job
from server.live_session import host_factory
from server.registry import SessionLimits, SessionRegistry
from server.routes import auth, belief, corrections, health, jobs, session_views, sessions, tours, web
from server.settings import Settings, check_data_folder
from server.store import Store


def create_app(
    *, data_dir: str | Path | None = None, settings: Settings | None = None, runner: JobRunner | None = None
) -> FastAPI:
    """Build the app; ``data_dir`` holds the database, uploaded blobs and the token."""
    cfg = settings or Settings.from_env(data_dir=Path(data_dir) if data_dir is not None else None)
    check_data_folder(cfg.data_dir)
    # The token is settled before serving, so it is printed once at start, not at the first request.
    token = load_or_create_token(cfg.data_dir, cfg.token)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        # Mapper threads are CPU-bound; a short switch interval keeps request threads' latency low.
        sys.setswitchinterval(cfg.switch_interval)
        store = Store(cfg.db_path, cfg.blob_dir, synchronous="FULL" if cfg.durability == "power" else "NORMAL",
                      blob_grace_seconds=cfg.blob_grace_seconds)  # fmt: skip
        store.sweep()  # what a killed server left: tmp/, partial uploads, unreferenced blobs
        app.state.logins = LoginSessions(cfg.db_path, token=token, lifetime=cfg.login_seconds)
        registry = SessionRegistry(store, host=host_factory(cfg.mappers), limits=SessionLimits.of(cfg),
                                   camera_model=cfg.camera_model)
        manager = JobManager(store, runner or LocalJobRunner(cfg.job_workers), paced_workers=cfg.paced_job_workers)
        manager.register("log", make_log_job(registry, batch_pause=cfg.log_batch_pause_seconds))
        manager.register(
            "communities", make_communities_job(store, data_root=cfg.data_root, dense_max_frames=cfg.dense_max_frames)
        )
        app.state.store, app.state.registry, app.state.jobs = store, registry, manager
        app.state.viewer_host = app.state.viewers = app.state.job_viewers = None
        if cfg.viewer:
            from server.viewer_host import CommunityViewerPool, ViewerPool, start_viewer_host

            app.state.viewer_host = host = start_viewer_host(cfg)
            app.state.viewers = ViewerPool(registry, host)
            app.state.job_viewers = CommunityViewerPool(host)
        manager.resume()
        try:
            yield
        finally:
            manager.shutdown()
            if app.state.viewers is not None:
                app.state.viewers.close()
            if app.state.job_viewers is not None:
                app.state.job_viewers.close()
            if app.state.viewer_host is not None:
                app.state.viewer_host.close()
            registry.close()
            app.state.logins.close()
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

    # Authentication and body limits before any route reads a body (server/guard.py).
    app.add_middleware(Guard, settings=cfg)
    errors.install(app)
    for module in (health, auth, sessions, session_views, belief, corrections, tours, jobs, web):
        app.include_router(module.router)
    if cfg.viewer:
        from server.routes import viewer

        app.include_router(viewer.router)
    return app
