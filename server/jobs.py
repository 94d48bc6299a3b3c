"""Background jobs: a small runner interface, a local thread-pool default, and the job table.

A job's state lives in the store (``queued`` → ``running`` → ``done``/``failed``/``cancelled``)
with its progress, so ``GET /api/jobs/{id}`` and the SSE stream read one place, and jobs left
``queued``/``running`` by a crash are resumed at the next start. A different runner (Ray,
Dask) only has to implement :class:`JobRunner`.

A *paced* job (params ``speed`` > 0: a replay a viewer watches unfold) spends its time asleep; it runs in its
own lane of threads (``paced_workers``) so it never holds a thread the other jobs wait for, and its sleeps
wait on its cancel flag, so a cancel ends it at once. When a job ends, :meth:`server.store.Store.collect`
removes the blobs and folders nothing live names any more.
"""

from __future__ import annotations

import logging
import secrets
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Protocol

from server.store import JobRow, Store

TERMINAL = ("done", "failed", "cancelled")
log = logging.getLogger(__name__)


class Cancelled(Exception):
    """Raised inside a job body when its cancel flag is set."""


class JobRunner(Protocol):
    """Where job bodies run. ``submit`` must not block; ``shutdown`` stops taking work."""

    def submit(self, fn: Callable[[], None]) -> Future[None]: ...

    def shutdown(self) -> None: ...


class LocalJobRunner:
    """The default: a thread pool in the server process (log replay feeds the in-process session)."""

    def __init__(self, workers: int = 2, *, prefix: str = "semmap-job") -> None:
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix=prefix)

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

    def sleep(self, seconds: float) -> None:
        """Wait ``seconds``, woken at once by a cancel (or the server shutting down): then :class:`Cancelled`."""
        self.jobs.flag(self.id).wait(min(max(0.0, seconds), threading.TIMEOUT_MAX))
        self.check_cancel()


def is_paced(params: dict[str, Any]) -> bool:
    """A replay paced to wall-clock time (``speed`` tour seconds per second) runs in the paced lane."""
    return bool(params.get("speed"))


JobBody = Callable[[JobContext], Any]


class JobManager:
    """Submits job bodies by kind, tracks cancel flags, resumes unfinished jobs."""

    def __init__(self, store: Store, runner: JobRunner, *, paced_workers: int = 8) -> None:
        self.store = store
        self.runner = runner
        self.paced = LocalJobRunner(paced_workers, prefix="semmap-paced-job")
        self.kinds: dict[str, JobBody] = {}
        self._cancel: dict[str, threading.Event] = {}
        self._lock = threading.Lock()
        self._closing = threading.Event()

    def register(self, kind: str, body: JobBody) -> None:
        self.kinds[kind] = body

    def create(self, kind: str, *, session: str | None, blob: str | None, params: dict[str, Any]) -> str:
        job_id = secrets.token_hex(6)
        self.store.add_job(job_id, kind, session, blob, params)
        self._start(job_id, paced=is_paced(params))
        return job_id

    def _start(self, job_id: str, *, paced: bool) -> None:
        self.flag(job_id)
        (self.paced if paced else self.runner).submit(lambda: self._run(job_id))

    def resume(self) -> list[str]:
        """Start again every job a previous process left unfinished; returns their ids."""
        rows = self.store.jobs(states=("queued", "running"))
        for row in rows:
            self._start(row.id, paced=is_paced(row.params))
        return [row.id for row in rows]

    def flag(self, job_id: str) -> threading.Event:
        """The job's cancel flag (set by :meth:`cancel`, and for every job at shutdown)."""
        with self._lock:
            flag = self._cancel.setdefault(job_id, threading.Event())
        if self._closing.is_set():
            flag.set()
        return flag

    def cancel_requested(self, job_id: str) -> bool:
        flag = self._cancel.get(job_id)
        return self._closing.is_set() or (flag is not None and flag.is_set())

    def cancel(self, job_id: str) -> JobRow | None:
        row = self.store.job(job_id)
        if row is None or row.state in TERMINAL:
            return row
        self.flag(job_id).set()
        if row.state == "queued":
            self.store.update_job(job_id, state="cancelled")
        return self.store.job(job_id)

    def _run(self, job_id: str) -> None:
        try:
            self._run_body(job_id)
        finally:
            if not self._closing.is_set():
                try:
                    self.store.collect()
                except Exception:  # collection is housekeeping: a failure must not hide the job's end
                    log.exception("collecting blobs after job %s", job_id)

    def _run_body(self, job_id: str) -> None:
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
        with self._lock:
            flags = list(self._cancel.values())
        for flag in flags:  # wakes paced sleeps; the jobs stay "running" for the next start
            flag.set()
        self.runner.shutdown()
        self.paced.shutdown()
