"""The sessions the server knows: rows in the store, each loaded in memory on first use and unloaded when idle.

A loaded session is a :class:`LiveSession` (its apply worker and, once it maps or is read, its mapper process).
The store holds every record, so unloading loses nothing: the next use replays the records into a new mapper,
the same code path as a restart, hence the same map. Limits (:class:`SessionLimits`): sessions in the store,
sessions loaded at once (the least recently used idle one makes room), and the idle time after which a session
is unloaded. A session in use (a request or job holds it: :meth:`SessionRegistry.acquire`), with records still
to apply, or watched (``keep_loaded``, e.g. a viewer with a client) is never unloaded.
"""

from __future__ import annotations

import secrets
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass

from server.live_session import HostFactory, LiveSession
from server.mapper_host import InProcessHost
from server.store import SessionRow, Store


@dataclass(frozen=True)
class SessionLimits:
    """The registry's share of :class:`server.settings.Settings` (same names and meaning)."""

    max_sessions: int = 1000
    max_loaded_sessions: int = 16
    session_idle_seconds: float = 600.0
    read_workers: int = 4

    @classmethod
    def of(cls, settings: object) -> SessionLimits:
        return cls(**{name: getattr(settings, name) for name in cls.__dataclass_fields__})


class SessionLimitError(Exception):
    """Creating a session past ``max_sessions`` (the message names the limit)."""


class SessionsBusy(Exception):
    """Loading a session past ``max_loaded_sessions`` while every loaded one is in use."""


class SessionRegistry:
    """Creates, finds, lists and deletes sessions; owns their :class:`LiveSession` objects."""

    def __init__(
        self, store: Store, *, host: HostFactory = InProcessHost, limits: SessionLimits | None = None,
        camera_model: str = "builtin",
    ) -> None:
        self.store = store
        self.host = host
        self.camera_model = camera_model  # Settings.camera_model, for every session's mapper
        self.limits = limits or SessionLimits()
        self._live: dict[str, LiveSession] = {}
        self._loading: dict[str, threading.Event] = {}  # sessions being replayed into memory now
        self._lock = threading.Lock()
        self.on_delete: list[Callable[[str], None]] = []  # e.g. the viewer pool stopping the session's viewer
        self.on_unload: list[Callable[[str], None]] = []  # the same, when an idle session is unloaded
        self.keep_loaded: list[Callable[[str], bool]] = []  # True: do not unload it (e.g. a viewer has a client)
        self.unloaded = 0  # sessions unloaded so far (idle or to make room)
        #: Host calls of reads run here, off the event loop and off the request thread pool.
        self.read_pool = ThreadPoolExecutor(max_workers=self.limits.read_workers, thread_name_prefix="semmap-read")
        self._closing = threading.Event()
        self._reaper = threading.Thread(target=self._reap, name="semmap-session-reaper", daemon=True)
        self._reaper.start()

    def create(self, *, name: str, particles: int, seed: int, language: bool, profile: str = "paper") -> SessionRow:
        """Store a new session (not loaded: its mapper starts at first use); :class:`SessionLimitError` past
        ``max_sessions``."""
        row = SessionRow(
            id=secrets.token_hex(6), name=name, created=time.time(), particles=particles, seed=seed, language=language,
            profile=profile,
        )
        with self._lock:
            held = len(self.store.sessions())
            if held >= self.limits.max_sessions:
                raise SessionLimitError(
                    f"sessions: the server holds {held} sessions, its limit (max_sessions = "
                    f"{self.limits.max_sessions}); delete one first"
                )
            self.store.add_session(row)
        return row

    def get(self, session_id: str) -> LiveSession | None:
        """The loaded session, loading it (a replay of its records, outside the registry's lock) if needed; None if
        there is no such session. :class:`SessionsBusy` when ``max_loaded_sessions`` are loaded and none can make
        room (the least recently used idle one is unloaded to make room)."""
        while True:
            with self._lock:
                live = self._live.get(session_id)
                if live is not None:
                    live.last_used = time.monotonic()
                    return live
                loading = self._loading.get(session_id)
                if loading is None:
                    self._check_room()
                    loading = self._loading[session_id] = threading.Event()
                    break
            loading.wait()  # another request is loading it: use that one
        evicted: LiveSession | None = None
        try:
            row = self.store.session(session_id)
            if row is None:
                return None
            live = LiveSession(row, self.store, host=self.host, read_pool=self.read_pool, camera_model=self.camera_model)
            with self._lock:
                try:
                    evicted = self._check_room()
                except SessionsBusy:
                    live.stop()
                    raise
                if evicted is not None:
                    del self._live[evicted.row.id]
                self._live[session_id] = live
        finally:
            with self._lock:
                self._loading.pop(session_id).set()
        if evicted is not None:
            self._unload(evicted)
        return live

    def _check_room(self) -> LiveSession | None:
        """None if one more session fits, else the idle session to unload for it; :class:`SessionsBusy` if none
        can go. Caller holds ``_lock``."""
        if len(self._live) < self.limits.max_loaded_sessions:
            return None
        victim = self._least_recently_used()
        if victim is None:
            raise SessionsBusy(
                f"session_id: {len(self._live)} sessions are loaded and in use (max_loaded_sessions = "
                f"{self.limits.max_loaded_sessions}); retry later"
            )
        return victim

    def acquire(self, session_id: str, *, load: bool = True) -> LiveSession | None:
        """:meth:`get` (or only a loaded session, ``load=False``) marked in use until :meth:`release`."""
        live = self.get(session_id) if load else self.loaded(session_id)
        if live is not None:
            with self._lock:
                live.users += 1
                if self._live.get(session_id) is not live:  # unloaded in between: load again
                    live.users -= 1
                    return self.acquire(session_id, load=load)
        return live

    def release(self, live: LiveSession) -> None:
        with self._lock:
            live.users -= 1
            live.last_used = time.monotonic()

    @contextmanager
    def using(self, session_id: str) -> Iterator[LiveSession | None]:
        """The loaded session held in use for the ``with`` block (a job replaying into it), None if none."""
        live = self.acquire(session_id)
        try:
            yield live
        finally:
            if live is not None:
                self.release(live)

    def rows(self) -> list[SessionRow]:
        return self.store.sessions()

    def loaded(self, session_id: str) -> LiveSession | None:
        with self._lock:
            return self._live.get(session_id)

    def delete(self, session_id: str) -> bool:
        with self._lock:
            live = self._live.pop(session_id, None)
        if live is None and self.store.session(session_id) is None:
            return False
        for cb in self.on_delete:
            cb(session_id)
        if live is not None:
            live.stop()
        self.store.delete_session(session_id)
        return True

    # -- unloading ---------------------------------------------------------------------------
    def _unloadable(self, live: LiveSession, now: float) -> float:
        """How long ``live`` has been idle, or 0 if it must stay loaded. Caller holds ``_lock``."""
        idle = live.idle(now)
        if idle and any(keep(live.row.id) for keep in self.keep_loaded):
            return 0.0
        return idle

    def _least_recently_used(self) -> LiveSession | None:
        now = time.monotonic()
        idle = [(self._unloadable(live, now), live) for live in self._live.values()]
        idle = [(t, live) for t, live in idle if t > 0]
        return max(idle, key=lambda x: x[0])[1] if idle else None

    def _unload(self, live: LiveSession) -> None:
        for cb in self.on_unload:
            cb(live.row.id)
        live.stop()
        self.unloaded += 1

    def unload_idle(self) -> list[str]:
        """Unload every session idle for ``session_idle_seconds``; returns their ids."""
        now = time.monotonic()
        with self._lock:
            idle = [live for live in self._live.values() if self._unloadable(live, now) >= self.limits.session_idle_seconds]
            for live in idle:
                del self._live[live.row.id]
        for live in idle:
            self._unload(live)
        return [live.row.id for live in idle]

    def _reap(self) -> None:
        period = min(max(self.limits.session_idle_seconds / 4, 0.2), 10.0)
        while not self._closing.wait(period):
            self.unload_idle()

    def close(self) -> None:
        self._closing.set()
        with self._lock:
            lives = list(self._live.values())
            self._live.clear()
        for live in lives:
            live.stop()
        self.read_pool.shutdown(wait=False, cancel_futures=True)
