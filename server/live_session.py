"""A mapping session in memory: its mapper, rebuilt by replaying its stored records, and its apply worker.

Requests append records to the store and hand them to this session's worker thread, which
pushes them into the :class:`~mapping.semantic_graph.SemanticGraphMapper` in sequence order.
So a post is acknowledged as soon as it is durable, and readers wait (:meth:`LiveSession.wait`)
until everything acknowledged before them has been applied: replay after a restart and live
ingestion are the same code path, hence the same map.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import queue
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from mapping.config import ParticleConfig, SemmapConfig
from mapping.events import event_from_record
from mapping.semantic_graph import SemanticGraphMapper
from server.store import EVENT, FINISH, SessionRow, Store

log = logging.getLogger(__name__)
Listener = Callable[["LiveSession"], None]


def session_config(row: SessionRow) -> SemmapConfig:
    """The same configuration ``semmap map --particles N --seed S`` runs with."""
    base = SemmapConfig()
    return base.model_copy(
        update={"particles": ParticleConfig(**{**base.particles.model_dump(), "count": row.particles, "seed": row.seed})}
    )


class LiveSession:
    """One session's mapper, guarded by ``lock``; ``applied`` records of ``next_seq`` have been pushed."""

    def __init__(self, row: SessionRow, store: Store) -> None:
        self.row = row
        self.store = store
        self.mapper = SemanticGraphMapper(session_config(row))
        self.lock = threading.RLock()  # held while the mapper changes or is read
        self.append_lock = threading.Lock()  # serialises seq assignment + store append
        self._applied_cv = threading.Condition()
        self.applied = 0
        self.node_count = 0
        self.region_count = 0
        self.finished = False
        self.error: str | None = None
        self.listeners: list[Listener] = []
        self.yield_seconds = 0.005
        self.last_batch_enqueued = 0.0  # perf_counter of the oldest record of the latest applied burst
        self.last_batch_applied = 0.0  # perf_counter when that burst had been applied
        self._digest = hashlib.sha256()
        self._queue: queue.SimpleQueue[tuple[str, str, float] | None] = queue.SimpleQueue()
        self.next_seq = 0
        self.last_t = -math.inf
        # Replay: every stored record goes through the worker like a live one.
        for _seq, kind, body in store.iter_records(row.id):
            self._enqueue(kind, body)
        last = store.last_event_body(row.id)
        if last is not None:
            self.last_t = float(json.loads(last)["t"])
        self._worker = threading.Thread(target=self._run, name=f"session-{row.id}", daemon=True)
        self._worker.start()

    # -- writing ----------------------------------------------------------------------------
    def _enqueue(self, kind: str, body: str) -> None:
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
            if kind == EVENT:
                self.last_t = max(self.last_t, float(json.loads(body)["t"]))
        return first

    # -- applying ---------------------------------------------------------------------------
    def _run(self) -> None:
        while (item := self._queue.get()) is not None:
            # Let the request that queued this record send its acknowledgement first: the mapper's
            # C++ calls hold the GIL for milliseconds at a time.
            time.sleep(self.yield_seconds)
            batch = [item]
            # Drain what is already queued so listeners (the viewer) run once per burst.
            while True:
                try:
                    nxt = self._queue.get_nowait()
                except queue.Empty:
                    break
                if nxt is None:
                    self._queue.put(None)
                    break
                batch.append(nxt)
            with self.lock:
                for kind, body, _ in batch:
                    self._apply(kind, body)
                self.node_count = len(self.mapper.nodes)
                self.region_count = len(self.mapper.ml_particle().topology.members) if self.node_count else 0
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

    def _apply(self, kind: str, body: str) -> None:
        self._digest.update(body.encode() + b"\n")
        if self.error is not None:
            return
        try:
            if kind == FINISH:
                self.mapper.finish()
                self.finished = True
                return
            event = event_from_record(json.loads(body), file="record", line=self.applied + 1)
            if event is not None:
                self.mapper.push(event)
        except Exception as exc:  # recorded and reported; the stored records stay for a fixed replay
            self.error = f"record {self.applied + 1}: {type(exc).__name__}: {exc}"

    def wait(self, seq: int | None = None, *, timeout: float = 600.0) -> bool:
        """Block until every record below ``seq`` (default: all acknowledged ones) has been applied."""
        target = self.next_seq if seq is None else seq
        with self._applied_cv:
            return self._applied_cv.wait_for(lambda: self.applied >= target, timeout=timeout)

    @contextmanager
    def reading(self, *, timeout: float = 600.0) -> Iterator[SemanticGraphMapper]:
        """The mapper, up to date with every acknowledged record, locked against the worker."""
        self.wait(timeout=timeout)
        with self.lock:
            yield self.mapper

    def digest(self) -> str:
        """``sha256:`` over the applied records' stored text, one per line (the session's ``provenance.input``)."""
        return "sha256:" + self._digest.copy().hexdigest()

    def stop(self) -> None:
        self._queue.put(None)
        self._worker.join(timeout=10)
