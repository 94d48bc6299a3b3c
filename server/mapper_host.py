"""Where a session's mapper runs: in this process, or in a child process of its own (the default).

The mapper's numerical core (iSAM2, scan matching) holds the GIL for milliseconds at a time, so
with many sessions in the web process every request waits behind the mappers (measured: p50 of
200 ms at 20 sessions × 5 scans/s). A child process per session keeps the web process free to
acknowledge. Both hosts offer the same calls: :meth:`apply` a burst of stored records,
:meth:`call` a module-level function ``fn(snapshot, *args)`` (a read-only view of the mapper's
:class:`~mapping.snapshot.MapSnapshot`) and return its result, and :meth:`restart` the mapper empty, skipping the
corrections the log undoes (mapping.corrections: an undo is a replay of the log without the correction). Views run next to the mapper and only their results
cross the pipe; the snapshot itself stays in the host.
"""

from __future__ import annotations

import importlib
import json
import multiprocessing as mp
import os
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from mapping.config import SemmapConfig
from mapping.corrections import ReplayNeeded
from mapping.events import AnyEvent, event_from_record
from mapping.semantic_graph import SemanticGraphMapper

FINISH = "finish"


@dataclass
class ApplyStatus:
    """What the web process keeps about a mapper after a burst."""

    nodes: int
    regions: int
    finished: bool
    error: str | None
    #: an applied correction was undone at this record index (from 0): the caller rebuilds the mapper (:meth:`restart`)
    #: and applies every record again; the records after it in the burst were not applied
    replay_from: int | None = None


#: A record for the mapper: its kind and its typed event, or its stored text when nothing decoded it yet (a replay).
HostRecord = tuple[str, str | AnyEvent]


class MapperHost(Protocol):
    def apply(self, records: list[HostRecord], first_index: int) -> ApplyStatus: ...

    def call(self, fn: Callable[..., Any], *args: Any) -> Any: ...

    def restart(self, withdrawn_corrections: list[int]) -> None: ...

    def close(self) -> None: ...


class _Core:
    """The mapper and the replay rules, shared by both hosts."""

    def __init__(self, config: SemmapConfig, withdrawn_corrections: list[int] | None = None) -> None:
        self.config = config
        self.mapper = SemanticGraphMapper(config, withdrawn_corrections=withdrawn_corrections or ())
        self.finished = False
        self.error: str | None = None

    def restart(self, withdrawn_corrections: list[int]) -> None:
        """A new, empty mapper that skips ``withdrawn_corrections`` (the records are applied again)."""
        self.mapper = SemanticGraphMapper(self.config, withdrawn_corrections=withdrawn_corrections)
        self.finished, self.error = False, None

    def apply(self, records: list[HostRecord], first_index: int) -> ApplyStatus:
        replay_from = None
        for i, (kind, body) in enumerate(records):
            if self.error is not None:
                break
            try:
                if kind == FINISH:
                    self.mapper.finish()
                    self.finished = True
                    continue
                # A stored record replayed is decoded here, once; a posted one arrives as its typed event.
                event = body if not isinstance(body, str) else \
                    event_from_record(json.loads(body), file="record", line=first_index + i + 1)
                if event is not None:
                    self.mapper.push(event)
            except ReplayNeeded:
                replay_from = first_index + i
                break
            except Exception as exc:  # reported; the stored records stay for a fixed replay
                self.error = f"record {first_index + i + 1}: {type(exc).__name__}: {exc}"
        nodes, regions = self.mapper.size()  # not a snapshot: a burst's status must not cost one
        return ApplyStatus(nodes=nodes, regions=regions, finished=self.finished, error=self.error,
                           replay_from=replay_from)

    def view(self, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(snapshot, *args)`` on the mapper's current snapshot; a view marked ``reads = "belief"`` gets the
        mapper's :meth:`~mapping.semantic_graph.SemanticGraphMapper.belief` (queries over every particle) instead."""
        source = self.mapper.belief() if getattr(fn, "reads", None) == "belief" else self.mapper.snapshot()
        return fn(source, *args)


class InProcessHost:
    """The mapper in this process (tests, debugging, a single session)."""

    def __init__(self, config: SemmapConfig) -> None:
        self._core = _Core(config)
        self._lock = threading.Lock()

    def apply(self, records: list[HostRecord], first_index: int) -> ApplyStatus:
        with self._lock:
            return self._core.apply(records, first_index)

    def call(self, fn: Callable[..., Any], *args: Any) -> Any:
        with self._lock:
            return self._core.view(fn, *args)

    def restart(self, withdrawn_corrections: list[int]) -> None:
        with self._lock:
            self._core.restart(withdrawn_corrections)

    def close(self) -> None:
        return None


def _resolve(name: str) -> Callable[..., Any]:
    module, _, attr = name.rpartition(".")
    return getattr(importlib.import_module(module), attr)


def _child(conn: Any, config_json: str, niceness: int) -> None:
    # Below the web process: when the cores are saturated, acknowledging a post comes before mapping it.
    if niceness:
        os.nice(niceness)
    core = _Core(SemmapConfig.model_validate_json(config_json))
    while True:
        try:
            op, payload = conn.recv()
        except EOFError:  # the web process is gone (even kill -9): stop with it
            return
        try:
            if op == "apply":
                conn.send(("ok", core.apply(*payload)))
            elif op == "call":
                name, args = payload
                conn.send(("ok", core.view(_resolve(name), *args)))
            elif op == "restart":
                conn.send(("ok", core.restart(payload)))
            else:
                conn.send(("ok", None))
                return
        except Exception as exc:  # a view failed: the caller re-raises it
            conn.send(("error", exc))


_CONTEXT: Any = None
# The guard comes first, so the forkserver is tied to the server while it imports the rest.
PRELOAD = ["server.forkserver_guard", "mapping.semantic_graph", "mapping.snapshot", "mapping.map_export", "server.views",
           "server.scene"]


def forkserver_context() -> Any:
    """The server's one forkserver context, preloaded with the mapping modules: fast, no fork of a threaded web
    process, and (:mod:`server.forkserver_guard`) gone with the server, children included, even after kill -9.

    multiprocessing keeps a single forkserver per process, so this must run before anything else in the
    server starts it (the community job's pool asks for ``get_context("forkserver")`` too and gets this one).
    """
    global _CONTEXT
    if _CONTEXT is None:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
        _CONTEXT = ctx
    return _CONTEXT


class ProcessHost:
    """The mapper in a child process; calls go over a pipe, one at a time."""

    def __init__(self, config: SemmapConfig, *, niceness: int = 10) -> None:
        ctx = forkserver_context()
        self._conn, child_conn = ctx.Pipe()
        self._proc = ctx.Process(target=_child, args=(child_conn, config.model_dump_json(), niceness), daemon=True)
        self._proc.start()
        child_conn.close()
        self._lock = threading.Lock()

    def _request(self, op: str, payload: Any) -> Any:
        with self._lock:
            self._conn.send((op, payload))
            status, value = self._conn.recv()
        if status == "error":
            raise value
        return value

    def apply(self, records: list[HostRecord], first_index: int) -> ApplyStatus:
        return self._request("apply", (records, first_index))  # type: ignore[no-any-return]

    def call(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self._request("call", (f"{fn.__module__}.{fn.__qualname__}", args))

    def restart(self, withdrawn_corrections: list[int]) -> None:
        self._request("restart", withdrawn_corrections)

    def close(self) -> None:
        try:
            self._request("stop", None)
        except (OSError, EOFError):
            pass
        self._proc.join(timeout=5)
        if self._proc.is_alive():
            self._proc.kill()
        self._conn.close()
