"""Background jobs: a small runner interface, a local thread-pool default, and the job table.

A job's state lives in the store (``queued`` → ``running`` → ``done``/``failed``/``cancelled``)
with its progress, so ``GET /api/jobs/{id}`` and the SSE stream read one place, and jobs left
``queued``/``running`` by a crash are resumed at the next start. A different runner (Ray,
Dask) only has to implement :class:`JobRunner`.
"""

from __future__ import annotations

import secrets
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Protocol

from server.store import JobRow, Store

TERMINAL = ("done", "failed", "cancelled")


class Cancelled(Exception):
    """Raised inside a job body when its cancel flag is set."""


class JobRunner(Protocol):
    """Where job bodies run. ``submit`` must not block; ``shutdown`` stops taking work."""

    def submit(self, fn: Callable[[], None]) -> Future[None]: ...

    def shutdown(self) -> None: ...


class LocalJobRunner:
    """The default: a thread pool in the server process (log replay feeds the in-process session)."""

    def __init__(self, workers: int = 2) -> None:
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="semmap-job")

    def submit(self, fn: Callable[[], None]) -> Future[None]:
        return self._pool.submit(fn)

    def shutdown(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)


class JobContext:
    """What a job body sees: its row, progress reporting, the cancel check."""

    def __init__(self, jobs: JobManager, row: JobRow) -> None:
        self.jobs = jobs
        self.row = row
        self.id = row.id

    def progress(self, fraction: float) -> None:
        self.jobs.store.update_job(self.id, progress=max(0.0, min(1.0, float(fraction))))

    def check_cancel(self) -> None:
        if self.jobs.cancel_requested(self.id):
            raise Cancelled()


JobBody = Callable[[JobContext], Any]


class JobManager:
    """Submits job bodies by kind, tracks cancel flags, resumes unfinished jobs."""

    def __init__(self, store: Store, runner: JobRunner) -> None:
        self.store = store
        self.runner = runner
        self.kinds: dict[str, JobBody] = {}
        self._cancel: dict[str, threading.Event] = {}
        self._lock = threading.Lock()
        self._closing = threading.Event()

    def register(self, kind: str, body: JobBody) -> None:
        self.kinds[kind] = body

    def create(self, kind: str, *, session: str | None, blob: str | None, params: dict[str, Any]) -> str:
        job_id = secrets.token_hex(6)
        self.store.add_job(job_id, kind, session, blob, params)
        self._start(job_id)
        return job_id

    def _start(self, job_id: str) -> None:
        with self._lock:
            self._cancel.setdefault(job_id, threading.Event())
        self.runner.submit(lambda: self._run(job_id))

    def resume(self) -> list[str]:
        """Start again every job a previous process left unfinished; returns their ids."""
        ids = [j.id for j in self.store.jobs(states=("queued", "running"))]
        for job_id in ids:
            self._start(job_id)
        return ids

    def cancel_requested(self, job_id: str) -> bool:
        flag = self._cancel.get(job_id)
        return self._closing.is_set() or (flag is not None and flag.is_set())

    def cancel(self, job_id: str) -> JobRow | None:
        row = self.store.job(job_id)
        if row is None or row.state in TERMINAL:
            return row
        with self._lock:
            self._cancel.setdefault(job_id, threading.Event()).set()
        if row.state == "queued":
            self.store.update_job(job_id, state="cancelled")
        return self.store.job(job_id)

    def _run(self, job_id: str) -> None:
        row = self.store.job(job_id)
        if row is None or row.state in TERMINAL:
            return
        if self.cancel_requested(job_id) and not self._closing.is_set():
            self.store.update_job(job_id, state="cancelled")
            return
        body = self.kinds.get(row.kind)
        if body is None:
            self.store.update_job(job_id, state="failed", error=f"kind: no runner for job kind {row.kind!r}")
            return
        self.store.update_job(job_id, state="running")
        try:
            result = body(JobContext(self, row))
        except Cancelled:
            # At shutdown the job stays "running" so the next start resumes it.
            if not self._closing.is_set():
                self.store.update_job(job_id, state="cancelled")
            return
        except Exception as exc:
            self.store.update_job(job_id, state="failed", error=str(exc) or type(exc).__name__)
            return
        self.store.update_job(job_id, state="done", progress=1.0, result=result)

    def shutdown(self) -> None:
        self._closing.set()
        self.runner.shutdown()
