"""Where the viser servers run: one child process, in a network namespace of its own (the web process's side).

viser has no authentication: anyone who can connect to its port watches a session's map and moves its
GUI. So no viser server listens in the web process. They all run in one *viewer host*, a child process
(:mod:`server.viewer_child`, forked from the mapper's forkserver) that first enters a new user and
network namespace (:func:`server.netns.isolate`): their ports are on a loopback no other process of
the machine can reach, and the only way in is the authenticated proxy (:mod:`server.routes.viewer`).
For each proxied websocket the host connects to the viser port inside its namespace and hands the
connected socket to the web process over a socketpair (``SCM_RIGHTS``); nothing listens for it, not
even a Unix socket on disk.

Where user namespaces are not allowed, the host runs the same way without one (viser's ports on the
host's loopback, as before): a warning at start and ``viewer_isolation: "loopback"`` in ``/api/health``.

The web process and the host talk over a pipe (:class:`server.viewer_peer.Peer`): the host asks for scene states (the web
process runs ``live.query(scene_state, ...)`` against the mapper), the web process tells it when a
burst was applied and asks for the viewer's statistics.
"""

from __future__ import annotations

import logging
import socket
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Generic, Literal, Protocol, TypeVar

from server.viewer_peer import HostGone, Peer

if TYPE_CHECKING:
    from server.live_session import LiveSession
    from server.registry import SessionRegistry
    from server.settings import Settings

log = logging.getLogger(__name__)

Isolation = Literal["namespace", "loopback", "off"]
START_TIMEOUT_S = 300.0  # the host imports viser before it answers


@dataclass
class _Generation:
    """One run of the host process (a new one starts after it died)."""

    proc: Any
    peer: Peer
    fds: socket.socket
    ready: threading.Event = field(default_factory=threading.Event)
    problem: str | None = None  # why the host is not in a namespace of its own (None: it is)
    fd_lock: threading.Lock = field(default_factory=threading.Lock)


class ViewerHost:
    """The web process's handle on the viewer host: started at the first viewer, again if it died."""

    def __init__(self, *, bind: str = "127.0.0.1", isolate: bool = True, probe_problem: str | None = None) -> None:
        self.bind = bind
        self.isolate = isolate
        #: what ``/api/health`` reports; at start from :func:`server.netns.probe`, then from the host itself
        self.isolation: Isolation = "namespace" if isolate and probe_problem is None else "loopback"
        self._sessions: dict[str, LiveSession] = {}  # viewer key -> the session its scene is read from
        self._clients: dict[str, int] = {}  # viewer key -> connected viser clients (the host tells)
        self._lock = threading.Lock()
        self._gen: _Generation | None = None

    # -- the process ----------------------------------------------------------------------------
    def _generation(self) -> _Generation:
        with self._lock:
            gen = self._gen
            if gen is None or gen.peer.closed.is_set():
                gen = self._gen = self._start()
        if not gen.ready.wait(START_TIMEOUT_S) or gen.peer.closed.is_set():
            raise HostGone("viewer host: did not start")
        return gen

    def _start(self) -> _Generation:
        from server.mapper_host import forkserver_context
        from server.viewer_child import main

        ctx = forkserver_context()
        conn, child_conn = ctx.Pipe(duplex=True)
        fds, child_fds = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        proc = ctx.Process(target=main, args=(child_conn, child_fds, self.isolate), daemon=True, name="semmap-viewers")
        holder: list[_Generation] = []

        def ready(problem: str | None) -> None:
            gen = holder[0]
            gen.problem = problem
            if self.isolate and problem is not None:
                log.warning("viewer: no network namespace for the viser servers (%s): their ports are on the "
                            "host's loopback, where any local user can connect to them", problem)  # fmt: skip
            self.isolation = "namespace" if problem is None else "loopback"
            gen.ready.set()

        handlers = {"ready": ready, "scene": self._scene, "clients": self._set_clients}
        peer = Peer(conn, handlers, on_close=lambda: holder and holder[0].ready.set())
        holder.append(_Generation(proc, peer, fds))
        proc.start()
        child_conn.close()
        child_fds.close()
        return holder[0]

    def alive(self, generation: object) -> bool:
        gen = self._gen
        return gen is generation and gen is not None and not gen.peer.closed.is_set()

    def close(self) -> None:
        with self._lock:
            gen, self._gen = self._gen, None
        if gen is None:
            return
        gen.peer.close()  # the host reads end-of-file and exits
        gen.fds.close()
        gen.proc.join(timeout=10)
        if gen.proc.is_alive():
            gen.proc.kill()
            gen.proc.join(timeout=10)

    # -- what the host asks -----------------------------------------------------------------------
    def _scene(self, key: str, *args: Any) -> Any:
        from server.scene import scene_state

        live = self._sessions.get(key)
        if live is None:
            raise KeyError(f"viewer: no session for {key!r}")
        return live.query(scene_state, *args, fresh=False)

    def _set_clients(self, key: str, count: int) -> None:
        self._clients[key] = int(count)

    # -- what the web process asks ----------------------------------------------------------------
    def open(self, key: str, kind: str, *args: Any, live: LiveSession | None = None) -> tuple[object, int]:
        """Start viewer ``key`` in the host; returns (the host's generation, the viser port in its namespace)."""
        gen = self._generation()
        if live is not None:
            self._sessions[key] = live
        try:
            port = gen.peer.call(kind, key, self.bind, *args)
        except BaseException:
            self._sessions.pop(key, None)
            raise
        return gen, int(port)

    def notify(self, generation: object, method: str, *args: Any) -> None:
        if self.alive(generation):
            try:
                self._gen.peer.notify(method, *args)  # type: ignore[union-attr]
            except HostGone:
                pass

    def call(self, generation: object, method: str, *args: Any) -> Any:
        if not self.alive(generation):
            raise HostGone("viewer host: gone")
        return self._gen.peer.call(method, *args)  # type: ignore[union-attr]

    def forget(self, generation: object, key: str) -> None:
        self._sessions.pop(key, None)
        self._clients.pop(key, None)
        self.notify(generation, "close", key)

    def clients(self, key: str) -> int:
        return self._clients.get(key, 0)

    def connect(self, generation: object, key: str) -> socket.socket:
        """A TCP connection to viewer ``key``'s viser server, opened by the host inside its namespace."""
        gen = self._gen
        if gen is not generation or gen is None or gen.peer.closed.is_set():
            raise HostGone("viewer host: gone")
        with gen.fd_lock:
            gen.fds.settimeout(60.0)
            gen.fds.send(key.encode())
            msg, fds, _flags, _addr = socket.recv_fds(gen.fds, 1024, 1)
        if not fds:
            raise HostGone(f"viewer: {msg.decode(errors='replace') or 'host gone'}")
        return socket.socket(fileno=fds[0])


def start_viewer_host(cfg: Settings) -> ViewerHost:
    """The server's viewer host (its process starts at the first viewer); says at once, in the log, when the
    machine refuses the network namespace (:func:`server.netns.probe`)."""
    from server.netns import probe

    isolate = cfg.viewer_isolation == "namespace"
    problem = probe() if isolate else "viewer_isolation is loopback in the settings"
    if problem is not None:
        log.warning("viewer: no network namespace for the viser servers (%s): they will listen on the host's "
                    "loopback, where any local user can connect to them (docs/service.md)", problem)  # fmt: skip
    return ViewerHost(bind=cfg.viewer_host, isolate=isolate, probe_problem=problem if isolate else None)


class HostedViewer:
    """A viewer running in the host: what the routes read (port, statistics) and how the proxy connects."""

    def __init__(self, host: ViewerHost, key: str, kind: str, *args: Any, live: LiveSession | None = None) -> None:
        self.host = host
        self.key = key
        self._live = live
        if live is not None:
            # Listen first, then sync once after the start: no burst falls between the two.
            live.listeners.append(self._on_applied)
        try:
            self._gen, self.port = host.open(key, kind, *args, live=live)
        except BaseException:
            self._unlisten()
            raise
        if live is not None:
            self._on_applied(live)

    @property
    def alive(self) -> bool:
        return self.host.alive(self._gen)

    @property
    def clients(self) -> int:
        return self.host.clients(self.key)

    def _on_applied(self, live: LiveSession) -> None:
        gen = getattr(self, "_gen", None)
        if gen is not None:
            self.host.notify(gen, "applied", self.key, live.node_count, live.last_batch_enqueued, live.last_batch_applied)

    def stats(self) -> dict[str, Any]:
        """``updates`` (redraws), ``lags`` and ``ingest_lags`` (seconds) of a session viewer."""
        return dict(self.host.call(self._gen, "stats", self.key))

    def connect(self) -> socket.socket:
        return self.host.connect(self._gen, self.key)

    def _unlisten(self) -> None:
        if self._live is not None and self._on_applied in self._live.listeners:
            self._live.listeners.remove(self._on_applied)

    def close(self) -> None:
        self._unlisten()
        gen = getattr(self, "_gen", None)
        if gen is not None:
            self.host.forget(gen, self.key)


class _Closable(Protocol):
    def close(self) -> None: ...


V = TypeVar("V", bound=_Closable)


class KeyedViewers(Generic[V]):
    """Running viewers by key (a session or a job id), behind one lock; subclasses start them in ``get``."""

    def __init__(self) -> None:
        self._viewers: OrderedDict[str, V] = OrderedDict()
        self._lock = threading.Lock()

    def existing(self, key: str) -> V | None:
        with self._lock:
            return self._viewers.get(key)

    def close(self) -> None:
        with self._lock:
            viewers = list(self._viewers.values())
            self._viewers.clear()
        for v in viewers:
            v.close()


class ViewerPool(KeyedViewers[HostedViewer]):
    """Session viewers started on demand in the host, one per session, stopped with the session or the server."""

    def __init__(self, registry: SessionRegistry, host: ViewerHost) -> None:
        super().__init__()
        self.registry = registry
        self.host = host
        registry.on_delete.append(self.stop)
        registry.on_unload.append(self.stop)
        registry.keep_loaded.append(self.watched)

    def get(self, live: LiveSession) -> HostedViewer:
        with self._lock:
            v = self._viewers.get(live.row.id)
            if v is not None and not v.alive:  # the host died: start the viewer in a new one
                v.close()
                v = None
            if v is None:
                v = self._viewers[live.row.id] = HostedViewer(self.host, f"session:{live.row.id}", "open_session",
                                                              live.row, live.node_count, live=live)  # fmt: skip
            return v

    def watched(self, session_id: str) -> bool:
        """True while someone has the session's viewer open (the registry keeps such a session loaded).

        Called under the registry's lock: reads the client count the host last reported, takes no lock."""
        v = self._viewers.get(session_id)
        return v is not None and v.alive and v.clients > 0

    def stop(self, session_id: str) -> None:
        with self._lock:
            v = self._viewers.pop(session_id, None)
        if v is not None:
            v.close()


class CommunityViewerPool(KeyedViewers[HostedViewer]):
    """Viewers of finished community jobs, started on demand in the host; the least recently opened one is
    stopped when more than ``limit`` run (each holds a port and threads)."""

    def __init__(self, host: ViewerHost, *, limit: int = 4) -> None:
        super().__init__()
        self.host = host
        self.limit = limit

    def get(self, job_id: str, folder: Path) -> HostedViewer:
        with self._lock:
            v = self._viewers.get(job_id)
            if v is not None and not v.alive:
                v.close()
                v = None
            if v is None:
                v = self._viewers[job_id] = HostedViewer(self.host, f"job:{job_id}", "open_community", str(folder), job_id)
            self._viewers.move_to_end(job_id)
            old = [self._viewers.popitem(last=False)[1] for _ in range(max(0, len(self._viewers) - self.limit))]
        for o in old:
            o.close()
        return v
