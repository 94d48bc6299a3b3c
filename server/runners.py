"""Job runners beyond the default thread pool: :class:`DaskJobRunner`, and the one setting that picks a runner.

``SEMMAP_JOB_RUNNER`` = ``local`` (default, :class:`server.jobs.LocalJobRunner`) or ``dask``. With ``dask``
the runner connects to ``SEMMAP_SCHEDULER`` (an existing cluster) or starts a loopback LocalCluster.

Why a job body itself still starts in a server thread: it owns the job's row in SQLite (progress, cancel
flag, final state) and, for log jobs, the in-process live session; neither can be pickled to another
machine. What moves to the cluster is the heavy, pure part — :meth:`DaskJobRunner.compute` for one call,
or :attr:`DaskJobRunner.client` for a partitioned stage (the ``communities`` job below sends descriptor
chunks and candidate-graph blocks to the workers). So a crash of the server leaves the job ``running`` in
the store and :meth:`server.jobs.JobManager.resume` starts it again, exactly as with the local runner.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import ExitStack
from pathlib import Path
from typing import Any, TypeVar

from mapping.batch.engine import engine_client
from mapping.config import DistributedConfig, UrbanConfig
from mapping.urban.communities import Cancelled as UrbanCancelled
from server.jobs import Cancelled, JobContext, JobRunner, LocalJobRunner

RUNNER_ENV = "SEMMAP_JOB_RUNNER"
RUNNERS = ("local", "dask")
T = TypeVar("T")


class DaskJobRunner:
    """:class:`server.jobs.JobRunner` whose jobs compute on Dask distributed (local cluster or ``scheduler``)."""

    def __init__(self, cfg: DistributedConfig | None = None, *, local_threads: int = 2) -> None:
        self._stack = ExitStack()
        self.client = self._stack.enter_context(engine_client(cfg or DistributedConfig()))
        self._pool = ThreadPoolExecutor(max_workers=local_threads, thread_name_prefix="semmap-dask-job")

    def submit(self, fn: Callable[[], None]) -> Future[None]:
        return self._pool.submit(fn)

    def compute(self, fn: Callable[..., T], /, *args: Any, **kwargs: Any) -> T:
        """Run ``fn(*args, **kwargs)`` on a worker and wait for its result (exceptions re-raised here)."""
        return self.client.submit(fn, *args, pure=False, **kwargs).result()  # type: ignore[no-any-return]

    def shutdown(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._stack.close()


def runner_from_env(job_workers: int = 2, env: dict[str, str] | None = None) -> JobRunner:
    """The runner ``$SEMMAP_JOB_RUNNER`` names; a clear error for any other value."""
    values = os.environ if env is None else env
    kind = values.get(RUNNER_ENV, "local") or "local"
    if kind == "local":
        return LocalJobRunner(job_workers)
    if kind == "dask":
        return DaskJobRunner(DistributedConfig(scheduler=values.get("SEMMAP_SCHEDULER") or None),
                             local_threads=job_workers)  # fmt: skip
    raise ValueError(f"{RUNNER_ENV}: {kind!r} is not one of {', '.join(RUNNERS)}")


def make_communities_job(runner: DaskJobRunner) -> Callable[[JobContext], dict[str, Any]]:
    """Body of a ``communities`` job: ``params = {"route": folder, "settings": {UrbanConfig fields}}``."""
    from mapping.batch.communities import distributed_communities

    def body(ctx: JobContext) -> dict[str, Any]:
        params = ctx.row.params
        route = Path(str(params["route"]))
        cfg = UrbanConfig.model_validate(params.get("settings") or {})

        def cancelled() -> bool:
            return ctx.jobs.cancel_requested(ctx.id)

        try:
            result = distributed_communities(
                route, client=runner.client, settings=cfg, progress=lambda f, _m: ctx.progress(f),
                should_cancel=cancelled,
            )  # fmt: skip
        except UrbanCancelled:
            raise Cancelled() from None  # the job manager's own type: "cancelled", or left to resume at shutdown
        return result.model_dump(mode="json")

    return body
