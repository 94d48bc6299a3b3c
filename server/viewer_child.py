"""The viewer host process: every viser server of the web process, in a network namespace of its own.

Started by :class:`server.viewer_host.ViewerHost` (forked from the server's forkserver, so it dies with
the server). :func:`main` isolates the process first (:func:`server.netns.isolate`, while it is still
single-threaded), then serves the web process's calls: start a session viewer
(:class:`server.viewer.SessionViewer`, drawing from a :class:`RemoteSession`) or a community viewer
(:class:`server.urban_viewer.CommunityViewer`), stop one, report statistics; and, on the socketpair, open
a TCP connection to a viewer's port inside the namespace and pass it back (``SCM_RIGHTS``).
"""

from __future__ import annotations

import logging
import os
import socket
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)


class RemoteSession:
    """What :class:`server.viewer.SessionViewer` reads of a session, here: its row, the last applied burst
    (told by the web process) and scene queries (run by the web process against the mapper)."""

    def __init__(self, key: str, row: Any, peer: Any) -> None:
        self.key = key
        self.row = row
        self._peer = peer
        self.node_count = -1  # until the web process's first note
        self.last_batch_enqueued = 0.0
        self.last_batch_applied = 0.0
        self.listeners: list[Callable[[RemoteSession], None]] = []
        self._cv = threading.Condition()
        self._dirty = False
        self._closed = False
        self._worker = threading.Thread(target=self._run, name=f"redraw-{key}", daemon=True)
        self._worker.start()

    def query(self, fn: Callable[..., Any], *args: Any, fresh: bool = True) -> Any:
        from server.scene import scene_state

        if fn is not scene_state:  # the only read the web process answers
            raise ValueError(f"viewer host: {fn.__qualname__} is not a viewer query")
        return self._peer.call("scene", self.key, *args)

    def applied(self, node_count: int, enqueued: float, applied: float) -> None:
        """A burst was applied (a note of the web process): redraw on this session's worker, bursts coalesced."""
        with self._cv:
            self.node_count, self.last_batch_enqueued, self.last_batch_applied = node_count, enqueued, applied
            self._dirty = True
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._dirty and not self._closed:
                    self._cv.wait()
                if self._closed:
                    return
                self._dirty = False
            for listener in list(self.listeners):
                try:
                    listener(self)
                except Exception:  # a failed redraw waits for the next burst
                    log.exception("viewer %s: redraw failed", self.key)

    def close(self) -> None:
        with self._cv:
            self._closed = True
            self._cv.notify()


class ViewerChild:
    """The host's viewers by key and the calls of the web process."""

    def __init__(self, conn: Any, fds: socket.socket) -> None:
        from server.viewer_peer import Peer

        self._viewers: dict[str, Any] = {}
        self._sessions: dict[str, RemoteSession] = {}
        self._ports: dict[str, tuple[str, int]] = {}
        self._lock = threading.Lock()
        handlers = {"open_session": self.open_session, "open_community": self.open_community, "close": self.close,
                    "stats": self.stats, "applied": self.applied}  # fmt: skip
        self.peer = Peer(conn, handlers)
        self._fds = fds
        threading.Thread(target=self._serve_connects, name="viewer-connects", daemon=True).start()

    def open_session(self, key: str, bind: str, row: Any, node_count: int) -> int:
        from server.viewer import SessionViewer

        self.close(key)
        live = RemoteSession(key, row, self.peer)
        live.node_count = node_count
        viewer = SessionViewer(live, host=bind)  # type: ignore[arg-type]
        count = lambda _client: self.peer.notify("clients", key, len(viewer.server.get_clients()))  # noqa: E731
        viewer.server.on_client_connect(count)
        viewer.server.on_client_disconnect(count)
        return self._keep(key, viewer, bind, live)

    def open_community(self, key: str, bind: str, folder: str, job_id: str) -> int:
        from server.urban_viewer import CommunityViewer

        self.close(key)
        return self._keep(key, CommunityViewer(Path(folder), job_id=job_id, host=bind), bind)

    def _keep(self, key: str, viewer: Any, bind: str, live: RemoteSession | None = None) -> int:
        with self._lock:
            self._viewers[key] = viewer
            self._ports[key] = (bind, int(viewer.port))
            if live is not None:
                self._sessions[key] = live
        return int(viewer.port)

    def applied(self, key: str, node_count: int, enqueued: float, applied: float) -> None:
        live = self._sessions.get(key)
        if live is not None:
            live.applied(node_count, enqueued, applied)

    def stats(self, key: str) -> dict[str, Any]:
        v = self._viewers.get(key)
        if v is None:
            raise KeyError(f"viewer: no viewer {key!r}")
        return {"updates": v.updates, "lags": list(v.lags), "ingest_lags": list(v.ingest_lags)}

    def close(self, key: str) -> None:
        with self._lock:
            viewer = self._viewers.pop(key, None)
            self._ports.pop(key, None)
            live = self._sessions.pop(key, None)
        if live is not None:
            live.close()
        if viewer is not None:
            viewer.close()

    def close_all(self) -> None:
        for key in list(self._viewers):
            self.close(key)

    def _serve_connects(self) -> None:
        """One request per datagram (a viewer key); the reply carries the connected socket, or says why not."""
        while True:
            try:
                key = self._fds.recv(1024).decode()
            except OSError:
                return
            if not key:  # the web process is gone
                return
            where = self._ports.get(key)
            try:
                if where is None:
                    raise OSError(f"no viewer {key!r}")
                with socket.create_connection(where, timeout=30) as conn:
                    conn.settimeout(None)
                    socket.send_fds(self._fds, [b"ok"], [conn.fileno()])
            except OSError as exc:
                try:
                    self._fds.send(str(exc).encode()[:1000] or b"connect failed")
                except OSError:
                    return


def main(conn: Any, fds: socket.socket, isolate: bool) -> None:
    """The host's entry point (a forkserver child: single-threaded until viser starts)."""
    from server.netns import isolate as enter_namespace

    problem = enter_namespace() if isolate else "viewer_isolation is loopback in the settings"
    import viser  # noqa: F401 (imported before the first call: the start of a viewer waits for nothing else)

    child = ViewerChild(conn, fds)
    child.peer.notify("ready", problem)
    child.peer.closed.wait()  # end-of-file: the web process closed the pipe or died
    child.close_all()
    os._exit(0)
