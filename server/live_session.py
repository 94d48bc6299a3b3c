"""A mapping session in memory: its mapper (in a :mod:`~server.mapper_host`), rebuilt by replaying its
stored records, and its apply worker.

Requests append records to the store and hand them to this session's worker thread, which
feeds them to the mapper in sequence order. So a post is acknowledged as soon as it is durable,
and readers wait (:meth:`LiveSession.query`) until everything acknowledged before them has been
applied: replay after a restart and live ingestion are the same code path, hence the same map.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

from mapping.config import ParticleConfig, SemmapConfig
from mapping.events import AnyEvent, Withdrawals, event_from_record
from server.mapper_host import InProcessHost, MapperHost, ProcessHost
from server.store import EVENT, SessionRow, Store

log = logging.getLogger(__name__)
Listener = Callable[["LiveSession"], None]
HostFactory = Callable[[SemmapConfig], MapperHost]


def session_config(row: SessionRow) -> SemmapConfig:
    """The same configuration ``semmap map --particles N --seed S`` runs with."""
    base = SemmapConfig()
    return base.model_copy(
        update={"particles": ParticleConfig(**{**base.particles.model_dump(), "count": row.particles, "seed": row.seed})}
    )


def host_factory(kind: str) -> HostFactory:
    return ProcessHost if kind == "process" else InProcessHost


def narration_event(body: str, *, line: int = 0) -> AnyEvent | None:
    """The event of a stored record's text when it is an utterance or a withdraw (what :class:`Withdrawals`
    counts), else None. A text test comes first (``canonical`` writes ``"type":"…"`` without spaces), so scans are
    not parsed."""
    if '"type":"utterance"' not in body and '"type":"withdraw"' not in body:
        return None
    return event_from_record(json.loads(body), file="record", line=line)


def first_withdrawal_error(state: Withdrawals, bodies: list[str]) -> tuple[int, str] | None:
    """(position, message) of the first record text in ``bodies`` that breaks the withdraw rule after the events
    ``state`` has seen, or None; ``state`` is not changed."""
    trial = state.copy()
    for i, body in enumerate(bodies):
        event = narration_event(body, line=i)
        bad = trial.check(event) if event is not None else None
        if bad is not None:
            return i, bad
    return None


class LiveSession:
    """One session's mapper; ``applied`` of ``next_seq`` stored records have been fed to it."""

    def __init__(self, row: SessionRow, store: Store, *, host: HostFactory = InProcessHost) -> None:
        self.row = row
        self.store = store
        self.host = host(session_config(row))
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
        self._queue: queue.SimpleQueue[tuple[str, str, float] | None] = queue.SimpleQueue()
        self.next_seq = 0
        self.last_t = -math.inf
        #: utterances stored so far and which were withdrawn (routes check a withdraw against it before storing)
        self.withdrawals = Withdrawals()
        # Replay: every stored record goes through the worker like a live one.
        for _seq, kind, body in store.iter_records(row.id):
            self._enqueue(kind, body)
        last = store.last_event_body(row.id)
        if last is not None:
            self.last_t = float(json.loads(last)["t"])
        self._stopping = threading.Event()
        self._worker = threading.Thread(target=self._run, name=f"session-{row.id}", daemon=True)
        self._worker.start()

    # -- writing ----------------------------------------------------------------------------
    def _enqueue(self, kind: str, body: str) -> None:
        event = narration_event(body, line=self.next_seq + 1) if kind == EVENT else None
        if event is not None:
            self.withdrawals.check(event)
        self.next_seq += 1
        self._queue.put((kind, body, time.perf_counter()))

    def append(self, records: list[tuple[str, str]], *, job: tuple[str, int] | None = None) -> int:
        """Store ``records`` durably at the next sequence numbers, then queue them; returns the first seq.

        Caller holds :attr:`append_lock` so checks of ``next_seq`` and the append are atomic."""
        first = self.next_seq
        self.store.append(self.row.id, first, records, job=job)
        for kind, body in records:
            self._enqueue(kind, body)
        for kind, body in records:
            if kind == "event":
                self.last_t = max(self.last_t, float(json.loads(body)["t"]))
        return first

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
            for _kind, body, _ in batch:
                self._digest.update(body.encode() + b"\n")
            try:
                status = self.host.apply([(k, b) for k, b, _ in batch], self.applied)
                self.node_count, self.region_count = status.nodes, status.regions
                self.finished, self.error = status.finished, status.error
            except Exception as exc:  # the host died: reads fail, the records stay stored
                self.error = f"mapper: {type(exc).__name__}: {exc}"
            self.last_batch_enqueued = batch[0][2]
            self.last_batch_applied = time.perf_counter()
            with self._applied_cv:
                self.applied += len(batch)
                self._applied_cv.notify_all()
            for listener in list(self.listeners):
                try:
                    listener(self)
                except Exception:  # a viewer failure must not stop mapping
                    log.exception("session %s: listener failed", self.row.id)

    def wait(self, seq: int | None = None, *, timeout: float = 600.0) -> bool:
        """Block until every record below ``seq`` (default: all acknowledged ones) has been applied."""
        target = self.next_seq if seq is None else seq
        with self._applied_cv:
            return self._applied_cv.wait_for(lambda: self.applied >= target, timeout=timeout)

    def query(self, fn: Callable[..., Any], *args: Any, fresh: bool = True) -> Any:
        """``fn(mapper, *args)`` in the mapper's host, after every acknowledged record (``fresh``) was applied."""
        if fresh:
            self.wait()
        return self.host.call(fn, *args)

    def digest(self) -> str:
        """``sha256:`` over the applied records' stored text, one per line (the session's ``provenance.input``)."""
        return "sha256:" + self._digest.copy().hexdigest()

    def stop(self) -> None:
        """Stop without applying what is still queued (it stays stored), then close the mapper host."""
        self._stopping.set()
        self._queue.put(None)
        self._worker.join(timeout=30)
        self.host.close()
