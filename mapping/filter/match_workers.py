"""Region matches of one proposal round, side by side on a second core (exact: the same results).

The region matches a particle samples in one proposal round (Algorithm 1 step 1c-d) all start from the
particle's estimate before any of them is added to its pose graph, so they are independent jobs. A
:class:`MatchJob` is a pure function of its inputs (two clouds, a guess, a configuration), so running jobs in
another process changes nothing but the wall time; the caller keeps its match cache and inserts results in
the order a single process would (:meth:`mapping.filter.region_matching.RegionMatcher.match_regions_many`), so a
run is reproducible whatever the schedule.

Workers: ``region_match.workers`` processes in all, the calling one included (``None``: one per
available core, at most 2, and 1 inside a multiprocessing child such as a server session, which must not
start workers of its own). The extra processes are ``python -m mapping.filter.match_workers`` children started on
the first parallel round and shared by every mapper of the process, one job at a time each: the caller takes
jobs from the front of the round while a worker takes them from the back. A worker exits at EOF on its
stdin, so it ends with its parent however the parent ends.
"""

from __future__ import annotations

import atexit
import hashlib
import multiprocessing as mp
import os
import pickle
import select
import struct
import subprocess
import sys
import threading
import traceback
import warnings
from collections import OrderedDict, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray

from mapping.config import ScanMatchConfig
from mapping.filter.scan_matching import ReferenceScan, ScanMatchResult, match_scans, prepare_reference
from mapping.geometry import transform_points

FloatArray = NDArray[np.float64]
COVER_DISTANCE = 1.0  # metres: a point this close to the other region's cloud lies over that region
MIN_COVER = 0.3  # share of R_i's cloud that must lie over R_j for a region match to count
MIN_INLIERS = 40
MAX_WORKERS = 2  # the machines this runs on have two cores; more would only queue


@dataclass(frozen=True)
class MatchVerdict:
    """The thresholds of a region-match verdict (``ScanMatchConfig`` / ``RegionMatchConfig`` values)."""

    inlier_distance: float
    min_conditioning: float
    accept_degenerate: bool
    region_match_fitness: float


@dataclass(frozen=True)
class MatchJob:
    """Match ``probe`` (R_i's thinned cloud) to ``reference_cloud`` (R_j's) from ``guess`` and judge it."""

    reference_cloud: FloatArray
    probe: FloatArray
    guess: FloatArray
    config: ScanMatchConfig
    verdict: MatchVerdict
    reference_key: tuple[object, ...] | None = field(default=None, compare=False)  # the caller's cache key
    current_cloud: FloatArray | None = field(default=None, compare=False, repr=False)  # R_i's full cloud, caller only

    def __getstate__(self) -> dict[str, object]:
        """A worker gets what it computes with: not the caller's cache key or R_i's full cloud."""
        return {**self.__dict__, "reference_key": None, "current_cloud": None}

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)

    @property
    def content_key(self) -> tuple[bytes, float]:
        """The reference's identity for a worker's cache: its cloud's bytes and the search grid."""
        return (hashlib.sha1(self.reference_cloud.tobytes()).digest(), self.config.search_resolution)


def judge(res: ScanMatchResult, reference: ReferenceScan, probe: FloatArray, v: MatchVerdict) -> tuple[ScanMatchResult, FloatArray | None]:
    """Region-match verdict: ICP converged (steps, RMSE, conditioning) and the overlap-restricted fitness holds.

    Two regions rarely cover the same extent, so the match is judged on the part of R_i's cloud that lies
    over R_j's (points within ``COVER_DISTANCE`` of it): at least ``region_match_fitness`` of those must be
    inliers, and they must be a fair share of R_i's cloud. A degenerate match (two stretches of one corridor:
    ICP can slide along its axis, so it may also run out of iterations) still proves that the regions are the
    same place, which is what a region edge asserts; with ``accept_degenerate`` it is accepted and its weak
    direction returned, so that the pose-graph constraint can leave that direction free
    (:func:`mapping.filter.closures.edge_information`).
    """
    q = transform_points(res.pose, probe)
    d, _ = reference.tree.query(q, distance_upper_bound=COVER_DISTANCE)
    near = np.isfinite(d)
    inliers = int((d <= v.inlier_distance).sum())
    covered = float(near.mean()) if len(near) else 0.0
    fitness = inliers / max(int(near.sum()), 1)
    reasons = [r.strip() for r in res.reason.split(";") if r.strip()]
    weak: FloatArray | None = None
    if res.conditioning < v.min_conditioning and v.accept_degenerate:
        reasons = [r for r in reasons if not r.startswith(("degenerate", "no convergence"))]
        _, vec = np.linalg.eigh(res.information[:2, :2])
        weak = vec[:, 0] / np.linalg.norm(vec[:, 0])
    if covered < MIN_COVER:
        reasons.append(f"only {covered:.2f} of the cloud over the other region")
    if fitness < v.region_match_fitness or inliers < MIN_INLIERS:
        reasons.append(f"overlap fitness {fitness:.2f} ({inliers} inliers)")
    verdict = ScanMatchResult(
        pose=res.pose, converged=not reasons, fitness=fitness, rmse=res.rmse, iterations=res.iterations,
        information=res.information, conditioning=res.conditioning, used_correlative=res.used_correlative,
        reason="; ".join(reasons),
    )
    return verdict, weak


def run_job(job: MatchJob, reference: ReferenceScan) -> tuple[ScanMatchResult, FloatArray | None]:
    """Correlative search + ICP of the job against its prepared ``reference``, then the verdict."""
    raw = match_scans(reference, job.probe, initial=job.guess, config=job.config)
    return judge(raw, reference, job.probe, job.verdict)


# -- worker side ---------------------------------------------------------------------------------------
_WORKER_REFERENCES: OrderedDict[tuple[bytes, float], ReferenceScan] = OrderedDict()
_WORKER_CACHE = 16  # prepared references a worker keeps (first in, first out)


def _remember(cache: OrderedDict[tuple[bytes, float], object], key: tuple[bytes, float], value: object) -> None:
    cache[key] = value
    while len(cache) > _WORKER_CACHE:
        cache.popitem(last=False)


def _remote(job: MatchJob) -> tuple[ScanMatchResult, FloatArray | None]:
    """In a worker: the job, with the reference prepared once per cloud (keyed by its content)."""
    key = job.content_key
    ref = _WORKER_REFERENCES.get(key)
    if ref is None:
        ref = prepare_reference(job.reference_cloud, config=job.config)
        _remember(_WORKER_REFERENCES, key, ref)
    return run_job(job, ref)


def _read_frame(stream: BinaryIO) -> bytes | None:
    head = stream.read(8)
    if len(head) < 8:
        return None
    (n,) = struct.unpack("<Q", head)
    body = stream.read(n)
    return body if len(body) == n else None


def _write_frame(stream: BinaryIO, obj: object) -> None:
    body = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(struct.pack("<Q", len(body)) + body)
    stream.flush()


def serve(inp: BinaryIO, out: BinaryIO) -> None:
    """The worker loop: one pickled job in, ``("ok", result)`` or ``("error", traceback)`` out, until EOF
    (which is also what the worker sees when its parent dies, however it dies)."""
    while (frame := _read_frame(inp)) is not None:
        try:
            reply: tuple[str, object] = ("ok", _remote(pickle.loads(frame)))
        except Exception:  # noqa: BLE001 - reported to the caller, which then runs the job itself
            reply = ("error", traceback.format_exc())
        _write_frame(out, reply)


# -- caller side ---------------------------------------------------------------------------------------
class _Worker:
    """A child ``python -m mapping.filter.match_workers`` fed over its stdin and stdout.

    Hand-written rather than ``concurrent.futures.ProcessPoolExecutor``, for what the pool cannot do and because
    it is faster here: it never re-imports the caller's main script (forkserver and spawn do) and never forks a
    process that may run threads (a web server, a progress bar); it ends at EOF on its stdin however its parent
    ends; the caller knows which worker prepared which reference (the queue order of :func:`run_round`); and a
    job's round trip (a 96 kB pickled pair of clouds, one job at a time) measured 2.6-3.0 ms against 12-20 ms
    through a one-worker forkserver ``ProcessPoolExecutor`` on the 2-core machine."""

    def __init__(self) -> None:
        root = str(Path(__file__).resolve().parents[2])  # the same mapping package as the caller's
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p))
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "mapping.filter.match_workers"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            env=env, close_fds=True,
        )
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self._in, self._out = self.proc.stdin, self.proc.stdout
        self.known: OrderedDict[tuple[bytes, float], object] = OrderedDict()  # mirrors the worker's cache

    def submit(self, job: MatchJob) -> None:
        _write_frame(self._in, job)
        if job.content_key not in self.known:
            _remember(self.known, job.content_key, None)

    def ready(self) -> bool:
        return bool(select.select([self._out], [], [], 0)[0])

    def result(self) -> tuple[ScanMatchResult, FloatArray | None]:
        frame = _read_frame(self._out)
        if frame is None:
            raise WorkerLost(f"region-match worker {self.proc.pid} ended (exit code {self.proc.poll()})")
        status, value = pickle.loads(frame)
        if status != "ok":
            raise WorkerLost(f"region-match worker {self.proc.pid} failed:\n{value}")
        return value  # type: ignore[no-any-return]

    def close(self) -> None:
        try:
            self._in.close()
            self.proc.wait(timeout=5)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.kill()


class WorkerLost(RuntimeError):
    """A worker died or raised; the caller runs the job itself."""


_WORKERS: list[_Worker] = []
_LOCK = threading.Lock()  # guards _WORKERS
_ROUND = threading.Lock()  # held by the round that is using the workers
_DISABLED: list[str] = []  # why parallel rounds were switched off in this process, if they were
STATS = {"remote_jobs": 0}  # jobs a worker returned, in this process


def resolve_workers(setting: int | None) -> int:
    """Processes for a round, the caller included: ``setting``, or (None) the available cores up to
    ``MAX_WORKERS``, and 1 in a multiprocessing child."""
    if setting is not None:
        return max(1, int(setting))
    if mp.parent_process() is not None:
        return 1
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    return max(1, min(MAX_WORKERS, cores))


def worker_pids() -> list[int]:
    """Process ids of the running workers."""
    with _LOCK:
        return [w.proc.pid for w in _WORKERS]


def _workers(extra: int) -> list[_Worker]:
    with _LOCK:
        while len(_WORKERS) < extra:
            if not _WORKERS:
                atexit.register(shutdown)
            _WORKERS.append(_Worker())
        return _WORKERS[:extra]


def shutdown() -> None:
    """Stop the worker processes (new ones start on the next parallel round)."""
    with _LOCK:
        workers = list(_WORKERS)
        _WORKERS.clear()
    for w in workers:
        w.close()


def run_round(
    jobs: Sequence[MatchJob],
    local: Callable[[MatchJob], tuple[ScanMatchResult, FloatArray | None]],
    *,
    workers: int,
    prepared_here: Callable[[MatchJob], bool] | None = None,
) -> list[tuple[ScanMatchResult, FloatArray | None]]:
    """Results of ``jobs`` in order. ``local`` runs jobs in this process from the front of a queue while (``workers``
    > 1) each worker process takes one job at a time from its back. The queue puts first the jobs whose reference
    is prepared here (``prepared_here``) and last those a worker has prepared, so neither side builds a
    likelihood field the other already holds. A worker that fails hands its job back to ``local`` and parallel
    rounds stop for this process (with a warning). A round that finds the workers busy (another mapper's round,
    in another thread) runs in this process."""
    if workers <= 1 or len(jobs) < 2 or _DISABLED or not _ROUND.acquire(blocking=False):
        return [local(j) for j in jobs]
    out: list[tuple[ScanMatchResult, FloatArray | None] | None] = [None] * len(jobs)
    lost: list[str] = []
    try:
        idle = _workers(workers - 1)
        known = set().union(*(w.known for w in idle))
        here = [prepared_here(j) if prepared_here else False for j in jobs]
        rank = [0 if h else 2 if j.content_key in known else 1 for j, h in zip(jobs, here)]
        pending = deque(sorted(range(len(jobs)), key=lambda i: (rank[i], i)))
        busy: list[tuple[int, _Worker]] = []
        while pending or busy:
            while idle and len(pending) > 1 and not lost:
                i, w = pending.pop(), idle.pop()
                try:
                    w.submit(jobs[i])
                    busy.append((i, w))
                except OSError as exc:  # the worker is gone (a broken pipe)
                    lost.append(f"worker {w.proc.pid}: {exc}")
                    pending.append(i)
            if pending:
                i = pending.popleft()
                out[i] = local(jobs[i])
            for i, w in [b for b in busy if not pending or b[1].ready()]:
                busy.remove((i, w))
                try:
                    out[i] = w.result()
                    STATS["remote_jobs"] += 1
                    idle.append(w)
                except WorkerLost as exc:
                    lost.append(str(exc))
                    pending.append(i)
    finally:
        _ROUND.release()
    if lost:
        _DISABLED.extend(lost)
        warnings.warn(f"region matches run in one process from now on: {lost[0]}", RuntimeWarning, stacklevel=3)
        shutdown()
    done = [r for r in out if r is not None]
    assert len(done) == len(jobs), "every job is taken from pending once and filled"
    return done


if __name__ == "__main__":
    serve(sys.stdin.buffer, sys.stdout.buffer)
