"""The pipe between the web process and the viewer host (:mod:`server.viewer_host`): calls with replies, and notes.

Both ends are our own processes (the same user, the same files): messages are pickled tuples.
"""

from __future__ import annotations

import itertools
import logging
import os
import socket
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

log = logging.getLogger(__name__)

CALL_TIMEOUT_S = 600.0  # a query waits for the mapper; generous on a busy machine, bounded all the same


class HostGone(RuntimeError):
    """The viewer host process ended (or never answered)."""


class Peer:
    """One end of the pipe between the web process and the viewer host: calls with replies, and notes.

    A call runs on a small thread pool (it may wait on the other side's calls); a note runs on the reader
    thread itself, in order (it must not block)."""

    def __init__(self, conn: Any, handlers: dict[str, Callable[..., Any]], *, on_close: Callable[[], None] | None = None,
                 workers: int = 8) -> None:  # fmt: skip
        self._conn = conn
        self._handlers = handlers
        self._on_close = on_close
        self._send_lock = threading.Lock()
        self._pending: dict[int, Future[Any]] = {}
        self._pending_lock = threading.Lock()
        self._ids = itertools.count()
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="viewer-peer")
        self.closed = threading.Event()
        self._reader = threading.Thread(target=self._read, name="viewer-peer-reader", daemon=True)
        self._reader.start()

    def call(self, method: str, *args: Any, timeout: float = CALL_TIMEOUT_S) -> Any:
        fut: Future[Any] = Future()
        with self._pending_lock:
            if self.closed.is_set():
                raise HostGone("viewer host: gone")
            ident = next(self._ids)
            self._pending[ident] = fut
        self._send(("call", ident, method, args))
        try:
            return fut.result(timeout)
        except TimeoutError as exc:
            raise HostGone(f"viewer host: no answer to {method} within {timeout:.0f} s") from exc
        finally:
            with self._pending_lock:
                self._pending.pop(ident, None)

    def notify(self, method: str, *args: Any) -> None:
        self._send(("note", method, args))

    def _send(self, message: tuple[Any, ...]) -> None:
        try:
            with self._send_lock:
                self._conn.send(message)
        except (OSError, ValueError) as exc:
            self._closed()
            raise HostGone(f"viewer host: {exc}") from exc

    def _read(self) -> None:
        try:
            while True:
                kind, *rest = self._conn.recv()
                if kind == "reply":
                    ident, ok, value = rest
                    with self._pending_lock:
                        fut = self._pending.get(ident)
                    if fut is not None:
                        fut.set_result(value) if ok else fut.set_exception(value)
                elif kind == "call":
                    self._pool.submit(self._serve, *rest)
                else:
                    method, args = rest
                    try:
                        self._handlers[method](*args)
                    except Exception:  # a bad note must not stop the reader
                        log.exception("viewer host: note %s failed", method)
        except (EOFError, OSError):
            pass
        finally:
            self._closed()

    def _serve(self, ident: int, method: str, args: tuple[Any, ...]) -> None:
        try:
            reply: tuple[Any, ...] = ("reply", ident, True, self._handlers[method](*args))
        except Exception as exc:  # re-raised by the caller
            reply = ("reply", ident, False, exc)
        try:
            self._send(reply)
        except HostGone:
            pass

    def _closed(self) -> None:
        with self._pending_lock:
            if self.closed.is_set():
                return
            self.closed.set()
            pending, self._pending = list(self._pending.values()), {}
        for fut in pending:
            if not fut.done():
                fut.set_exception(HostGone("viewer host: gone"))
        if self._on_close is not None:
            self._on_close()

    def close(self) -> None:
        try:
            # Shut the socket down before closing it: the reader thread, blocked in recv on it, would otherwise
            # keep it open (and the other end would never read end-of-file).
            with socket.socket(fileno=os.dup(self._conn.fileno())) as s:
                s.shutdown(socket.SHUT_RDWR)
        except (OSError, ValueError):
            pass
        try:
            self._conn.close()
        except OSError:
            pass
        self._closed()
        self._pool.shutdown(wait=False, cancel_futures=True)
