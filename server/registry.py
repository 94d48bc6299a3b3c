"""The sessions the server knows: rows in the store, each rebuilt in memory on first use."""

from __future__ import annotations

import secrets
import threading
import time
from collections.abc import Callable

from server.live_session import HostFactory, LiveSession
from server.mapper_host import InProcessHost
from server.store import SessionRow, Store


class SessionRegistry:
    """Creates, finds, lists and deletes sessions; owns their :class:`LiveSession` objects."""

    def __init__(self, store: Store, *, host: HostFactory = InProcessHost) -> None:
        self.store = store
        self.host = host
        self._live: dict[str, LiveSession] = {}
        self._lock = threading.Lock()
        self.on_delete: list[Callable[[str], None]] = []  # e.g. the viewer pool stopping the session's viewer

    def create(self, *, name: str, particles: int, seed: int, language: bool) -> LiveSession:
        row = SessionRow(
            id=secrets.token_hex(6), name=name, created=time.time(), particles=particles, seed=seed, language=language
        )
        self.store.add_session(row)
        return self.get(row.id)  # type: ignore[return-value]

    def get(self, session_id: str) -> LiveSession | None:
        with self._lock:
            live = self._live.get(session_id)
            if live is not None:
                return live
            row = self.store.session(session_id)
            if row is None:
                return None
            live = self._live[session_id] = LiveSession(row, self.store, host=self.host)
            return live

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

    def close(self) -> None:
        with self._lock:
            lives = list(self._live.values())
            self._live.clear()
        for live in lives:
            live.stop()
