"""A mapping session in memory: its mapper (in a :mod:`~server.mapper_host`), rebuilt by replaying its
stored records, and its apply worker.

Requests append records to the store and hand them to this session's worker thread, which
feeds them to the mapper in sequence order. So a post is acknowledged as soon as it is durable,
and readers wait (:meth:`LiveSession.read`) until everything acknowledged before them has been
applied: replay after a restart and live ingestion are the same code path, hence the same map.

A read waits on the event loop (an asyncio future the worker thread resolves), not in a thread, and
only then takes one thread of a small pool for the host call, one at a time per session: a session
far behind holds no thread while it catches up, so other sessions and ``/api/health`` answer at once.
The mapper host (a child process by default) starts at the first record applied or the first read.
"""

from __future__ import annotations

import asyncio
import dataclasses
import hashlib
import json
import logging
import math
import queue
import threading
import time
from collections.abc import Callable, Hashable
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

from mapping.config import SemmapConfig
from mapping.config_profiles import resolve_config
from mapping.events import AnyEvent, CorrectionLog, Withdrawals, event_from_record
from server.mapper_host import InProcessHost, MapperHost, ProcessHost
from server.store import EVENT, Record, SessionRow, Store

log = logging.getLogger(__name__)
Listener = Callable[["LiveSession"], None]
HostFactory = Callable[[SemmapConfig], MapperHost]


def session_config(row: SessionRow, *, camera_model: str = "builtin", image_dir: Path | None = None) -> SemmapConfig:
    """The same configuration ``semmap map --profile P --particles N --seed S --camera-model M`` runs with
    (``--no-language`` when the session was created with ``"language": false``: its utterances are stored but not
    grounded); image events name blobs, looked up in ``image_dir`` (the blob folder). A profile's
    ``nodes.odometry_delay_auto`` (the delay estimated from the whole log first, :func:`mapping.pipeline.map_path`)
    is resolved by the session's stored delay (:attr:`SessionRow.odometry_delay_s`: what a log job estimated from
    the session's first upload, :mod:`server.log_replay`), as the CLI resolves it from the log; a session fed
    live (no upload first) has no stored delay and maps with ``nodes.odometry_delay_s``."""
    config = profile_config(row, camera_model=camera_model, image_dir=image_dir)
    if config.nodes.odometry_delay_auto:
        delayed = {} if row.odometry_delay_s is None else {"nodes.odometry_delay_s": row.odometry_delay_s}
        config = config.with_overrides({"nodes.odometry_delay_auto": False, **delayed})
    return config


def profile_config(row: SessionRow, *, camera_model: str = "builtin", image_dir: Path | None = None) -> SemmapConfig:
    """The session's profile for its run, ``nodes.odometry_delay_auto`` as the profile sets it (what the CLI's
    ``map_path`` starts from; :func:`session_config` is what the session's mapper runs)."""
    return resolve_config(row.profile).for_run(
        particles=row.particles, seed=row.seed, language=row.language, camera_model=camera_model,
        image_dir=str(image_dir) if image_dir is not None else None)


def host_factory(kind: str) -> HostFactory:
    return ProcessHost if kind == "process" else InProcessHost


_COUNTED = ('"type":"utterance"', '"type":"withdraw"', '"type":"correction"', '"type":"withdraw_correction"')


def narration_event(body: str, *, line: int = 0) -> AnyEvent | None:
    """The event of a stored record's text when it is an utterance, a correction or the withdrawal of one (what
    :class:`Withdrawals` and :class:`CorrectionLog` count), else None. A text test comes first (``canonical`` writes
    ``"type":"…"`` without spaces), so a replay decodes no scan here: the mapper's host decodes those, once."""
    if not any(tag in body for tag in _COUNTED):
        return None
    return event_from_record(json.loads(body), file="record", line=line)


class MapperBehind(Exception):
    """A read waited its bound and the mapper had still not applied what was acknowledged before it."""

    def __init__(self, live: LiveSession, waited: float) -> None:
        self.retry_after = live.catch_up_estimate()
        super().__init__(
            f"session_id: session {live.row.id!r} is still mapping ({live.applied} of {live.next_seq} records applied "
            f"after waiting {waited:g} s); retry in about {self.retry_after} s"
        )


class SessionStopped(Exception):
    """The session was deleted (or the server is stopping) while a read waited for it."""


class LiveSession:
    """One session's mapper; ``applied`` of ``next_seq`` stored records have been fed to it."""

    def __init__(
        self, row: SessionRow, store: Store, *, host: HostFactory = InProcessHost, read_pool: Executor | None = None,
        camera_model: str = "builtin",
    ) -> None:
        self.row = row
        self.store = store
        self.camera_model = camera_model
        self._host_factory = host
        self._host: MapperHost | None = None
        self._host_lock = threading.Lock()
        self._read_pool = read_pool
        self._read_lock = asyncio.Lock()  # one pool thread per session: its host serves one call at a time anyway
        self._read_cache: dict[Hashable, tuple[int, Any]] = {}  # read -> (records applied before it ran, answer)
        #: requests and jobs using the session now, and when it was last used (the registry unloads idle ones)
        self.users = 0
        self.last_used = time.monotonic()
        self.apply_rate = 0.0  # records per second of recent bursts (for Retry-After)
        self._waiters: list[tuple[int, asyncio.AbstractEventLoop, asyncio.Future[bool]]] = []
        self._stopped = False
        self.append_lock = threading.Lock()  # serialises seq assignment + store append
        self._applied_cv = threading.Condition()
        self.applied = 0
        self.node_count = 0
        self.region_count = 0
        self.finished = False
        self.error: str | None = None
        self.listeners: list[Listener] = []
        self.last_batch_enqueued = 0.0  # perf_counter of the oldest record of the latest applied burst
        self.last_batch_applied = 0.0  # perf_counter when that burst had been applied
        self._digest = hashlib.sha256()
        #: (kind, stored text, the typed event when it is decoded already, time queued)
        self._queue: queue.SimpleQueue[tuple[str, str, AnyEvent | None, float] | None] = queue.SimpleQueue()
        self.next_seq = 0
        self.last_t = -math.inf
        #: utterances stored so far and which were withdrawn (routes check a withdraw against it before storing)
        self.withdrawals = Withdrawals()
        #: corrections stored so far and which were undone (the corrections routes check against it)
        self.corrections = CorrectionLog()
        # Replay: every stored record goes through the worker like a live one.
        for _seq, kind, body in store.iter_records(row.id):
            self._enqueue(Record(kind, body, narration_event(body, line=self.next_seq + 1) if kind == EVENT else None))
        last = store.last_event_body(row.id)
        if last is not None:
            self.last_t = float(json.loads(last)["t"])
        self._stopping = threading.Event()
        self._worker = threading.Thread(target=self._run, name=f"session-{row.id}", daemon=True)
        self._worker.start()

    # -- writing ----------------------------------------------------------------------------
    def _enqueue(self, record: Record) -> None:
        event = record.event
        if event is not None:
            # Named as a replay names it (``record:<seq + 1>``), so a live session and its replay are the same.
            where = f"record:{self.next_seq + 1}"
            if event.where != where:
                event = event.model_copy(update={"where": where})
            self.withdrawals.check(event)
            self.corrections.check(event)
        self.next_seq += 1
        self._queue.put((record.kind, record.body, event, time.perf_counter()))

    def append(self, records: list[Record], *, job: tuple[str, int] | None = None) -> int:
        """Store ``records`` durably at the next sequence numbers, then queue them; returns the first seq. Event
        records carry their typed event (:meth:`Record.of`): it travels on to the mapper, not the text.

        Caller holds :attr:`append_lock` so checks of ``next_seq`` and the append are atomic."""
        first = self.next_seq
        self.last_used = time.monotonic()
        self.store.append(self.row.id, first, [(r.kind, r.body) for r in records], job=job)
        for record in records:
            self._enqueue(record)
            if record.event is not None:
                self.last_t = max(self.last_t, record.event.t)
        return first

    # -- the mapper host ----------------------------------------------------------------------
    @property
    def host(self) -> MapperHost:
        """The mapper's host, started at first use (a child process forks only for a session that maps or is read)."""
        with self._host_lock:
            if self._host is None:
                if self._stopped:
                    raise SessionStopped(f"session_id: session {self.row.id!r} was unloaded or deleted")
                self._host = self._host_factory(
                    session_config(self.row, camera_model=self.camera_model, image_dir=self.store.blob_dir))
                if self.corrections.withdrawn:  # replay: the log's undone corrections are never applied
                    self._host.restart(self._withdrawn_corrections())
            return self._host

    def set_odometry_delay(self, delay_s: float) -> None:
        """Map with ``delay_s`` as the profile's auto delay (:func:`session_config`), stored with the session so a
        restart maps the same. Caller holds :attr:`append_lock` and the session has no records yet: a host a read
        started on the empty session is closed, and the next use starts one with the delay."""
        assert self.next_seq == 0, "the delay is set before the session's first record"
        self.store.set_odometry_delay(self.row.id, delay_s)
        with self._host_lock:
            self.row = dataclasses.replace(self.row, odometry_delay_s=float(delay_s))
            host, self._host = self._host, None
        if host is not None:
            host.close()

    def _withdrawn_corrections(self) -> list[int]:
        with self.append_lock:
            return sorted(self.corrections.withdrawn)

    def _replay(self, upto: int) -> Any:
        """An applied correction was undone: a new mapper skipping every undone correction, fed the stored records
        below ``upto`` again (mapping.corrections: the map of the log without it, as a restart builds it)."""
        host = self.host
        host.restart(self._withdrawn_corrections())
        status = None
        for start in range(0, upto, 500):
            rows = self.store.records(self.row.id, start, min(start + 500, upto))
            status = host.apply([(kind, body) for _, kind, body in rows], start)
        return status

    # -- applying ---------------------------------------------------------------------------
    def _run(self) -> None:
        while (item := self._queue.get()) is not None:
            batch = [item]
            # Drain what is already queued: one host call and one redraw per burst.
            while len(batch) < 500:
                try:
                    nxt = self._queue.get_nowait()
                except queue.Empty:
                    break
                if nxt is None:
                    self._queue.put(None)
                    break
                batch.append(nxt)
            if self._stopping.is_set():
                break  # deleted or shutting down: the records are stored; replay rebuilds the session
            for _kind, body, _, _ in batch:
                self._digest.update(body.encode() + b"\n")
            try:
                status = self.host.apply([(k, b if e is None else e) for k, b, e, _ in batch], self.applied)
                if status.replay_from is not None:
                    status = self._replay(self.applied + len(batch))
                self.node_count, self.region_count = status.nodes, status.regions
                self.finished, self.error = status.finished, status.error
            except Exception as exc:  # the host died: reads fail, the records stay stored
                self.error = f"mapper: {type(exc).__name__}: {exc}"
            self.last_batch_enqueued = batch[0][3]
            started, self.last_batch_applied = self.last_batch_applied, time.perf_counter()
            rate = len(batch) / max(self.last_batch_applied - max(started, batch[0][3]), 1e-3)
            self.apply_rate = rate if not self.apply_rate else 0.8 * self.apply_rate + 0.2 * rate
            self.last_used = time.monotonic()
            with self._applied_cv:
                self.applied += len(batch)
                self._applied_cv.notify_all()
                ready = [w for w in self._waiters if w[0] <= self.applied]
                self._waiters = [w for w in self._waiters if w[0] > self.applied]
            for _target, loop, fut in ready:
                _resolve_soon(loop, fut, True)
            for listener in list(self.listeners):
                try:
                    listener(self)
                except Exception:  # a viewer failure must not stop mapping
                    log.exception("session %s: listener failed", self.row.id)

    def wait(self, seq: int | None = None, *, timeout: float = 600.0) -> bool:
        """Block until every record below ``seq`` (default: all acknowledged ones) has been applied (threads only:
        request handlers use :meth:`applied_by`)."""
        target = self.next_seq if seq is None else seq
        with self._applied_cv:
            return self._applied_cv.wait_for(lambda: self.applied >= target, timeout=timeout)

    async def applied_by(self, seq: int | None = None, *, timeout: float) -> bool:
        """Wait on the event loop, holding no thread, until every record below ``seq`` (default: all acknowledged
        ones) has been applied; False after ``timeout`` s. :class:`SessionStopped` if the session stops meanwhile."""
        target = self.next_seq if seq is None else seq
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[bool] = loop.create_future()
        entry = (target, loop, fut)
        with self._applied_cv:
            if self.applied >= target:
                return True
            if self._stopped:
                raise SessionStopped(f"session_id: session {self.row.id!r} was deleted")
            self._waiters.append(entry)
        try:
            applied = await asyncio.wait_for(fut, timeout)
        except TimeoutError:
            return False
        finally:
            with self._applied_cv:
                if entry in self._waiters:
                    self._waiters.remove(entry)
        if not applied:
            raise SessionStopped(f"session_id: session {self.row.id!r} was deleted")
        return True

    def catch_up_estimate(self) -> int:
        """Seconds until the backlog is applied at the recent rate, 1..300 (a read's Retry-After)."""
        backlog = max(self.next_seq - self.applied, 0)
        return int(min(300, max(1, math.ceil(backlog / self.apply_rate)))) if self.apply_rate > 0 else 10

    async def read(
        self, fn: Callable[..., Any], *args: Any, timeout: float, encode: bool = False, share: Hashable | None = None
    ) -> Any:
        """``fn(snapshot, *args)`` in the mapper's host once every record acknowledged before the call is applied, on
        a thread of the read pool (an argument that is a callable is called there, just before; ``encode``: the
        result as JSON bytes, encoded there too, off the event loop). :class:`MapperBehind` when the mapper has not
        caught up within ``timeout`` s.

        Readers share answers: a read reuses the latest answer of the same read (``share``, default ``fn`` and
        ``args``) computed after at least the records it waited for, so 40 clients polling a map of a busy session
        cost one map per state they can see, not 40 host calls competing with the mapper for its host."""
        target = self.next_seq
        if not await self.applied_by(target, timeout=timeout):
            raise MapperBehind(self, timeout)
        key = (f"{fn.__module__}.{fn.__qualname__}", args, encode) if share is None else share
        try:
            hash(key)
        except TypeError:  # unhashable arguments: not shared
            key = None
        async with self._read_lock:
            hit = self._read_cache.get(key) if key is not None else None
            if hit is not None and hit[0] >= target:
                return hit[1]
            applied = self.applied

            def call() -> Any:
                result = self.host.call(fn, *(a() if callable(a) else a for a in args))
                return json.dumps(result).encode() if encode else result

            result = await asyncio.get_running_loop().run_in_executor(self._read_pool, call)
            if key is not None:
                self._read_cache.pop(key, None)
                self._read_cache[key] = (applied, result)
                while len(self._read_cache) > 8:  # a few distinct reads (labels, resolutions) at most
                    self._read_cache.pop(next(iter(self._read_cache)))
            return result

    def query(self, fn: Callable[..., Any], *args: Any, fresh: bool = True) -> Any:
        """``fn(snapshot, *args)`` in the mapper's host, after every acknowledged record (``fresh``) was applied
        (blocking: for threads that are not request handlers, e.g. the viewer's redraw)."""
        if fresh:
            self.wait()
        return self.host.call(fn, *args)

    def idle(self, now: float) -> float:
        """Seconds since the session was last used, or 0 while a request or job uses it or records wait."""
        if self.users or self.applied < self.next_seq:
            return 0.0
        return max(0.0, now - self.last_used)

    def digest(self) -> str:
        """``sha256:`` over the applied records' stored text, one per line (the session's ``provenance.input``)."""
        return "sha256:" + self._digest.copy().hexdigest()

    def stop(self) -> None:
        """Stop without applying what is still queued (it stays stored), then close the mapper host (if started)."""
        self._stopping.set()
        self._queue.put(None)
        self._worker.join(timeout=30)
        with self._applied_cv:
            self._stopped = True
            waiters, self._waiters = self._waiters, []
        for _target, loop, fut in waiters:
            _resolve_soon(loop, fut, False)
        with self._host_lock:
            host, self._host = self._host, None
        if host is not None:
            host.close()


def _resolve_soon(loop: asyncio.AbstractEventLoop, fut: asyncio.Future[bool], value: bool) -> None:
    """Resolve ``fut`` from any thread (a waiter that timed out meanwhile is left alone)."""

    def resolve() -> None:
        if not fut.done():
            fut.set_result(value)

    try:
        loop.call_soon_threadsafe(resolve)
    except RuntimeError:  # the loop is closed: nobody waits any more
        pass
