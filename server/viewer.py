"""A live viser viewer per session: the ML particle's semantic graph, redrawn after each applied burst.

Each viewer binds ``127.0.0.1`` on a port the OS picks (``port=0``: viser would otherwise
silently move to the next free port) and is reached through the main server's authenticated
proxy (:mod:`server.routes.viewer`). Updates are batched in ``server.atomic()`` so a client
never sees half a redraw; points use ``precision="float32"`` (viser's float16 default rounds
metre coordinates to centimetres at 20 m).
"""

from __future__ import annotations

import colorsys
import threading
import time
from collections import OrderedDict
from typing import Any, Generic, Protocol, TypeVar

import numpy as np

from server.live_session import LiveSession
from server.scene import Z_GRID, Z_NODES, SceneState, scene_state
from server.registry import SessionRegistry


def region_colour(region: int) -> tuple[float, float, float]:
    """A stable, well-spread colour per region id (golden-ratio hues)."""
    return colorsys.hsv_to_rgb((region * 0.618033988749895) % 1.0, 0.75, 0.95)


def _path_segments(xy: np.ndarray, z: float) -> np.ndarray:
    if len(xy) < 2:
        return np.zeros((0, 2, 3))
    a = np.column_stack([xy[:-1], np.full(len(xy) - 1, z)])
    b = np.column_stack([xy[1:], np.full(len(xy) - 1, z)])
    return np.stack([a, b], axis=1)


class SessionViewer:
    """The viser server of one session and the GUI controls that choose what it draws."""

    def __init__(self, live: LiveSession, *, host: str = "127.0.0.1") -> None:
        import viser

        self.live = live
        self.server = viser.ViserServer(host=host, port=0, label=f"semmap session {live.row.id}", verbose=False)
        self.port = int(self.server.get_port())
        self.lags: list[float] = []  # seconds from a burst being applied to its redraw being queued
        self.ingest_lags: list[float] = []  # seconds from its oldest record being stored to the same
        self.updates = 0
        self._grid_nodes = -1
        self._drawn_nodes = -1
        self._labels: dict[int, Any] = {}
        self._lock = threading.RLock()
        self._setting = False  # True while we move the slider ourselves (its callback must not redraw)
        gui = self.server.gui
        with gui.add_folder("Particles"):
            self.particle = gui.add_dropdown("particle", ["ML"] + [str(i) for i in range(live.row.particles)], initial_value="ML")
            self.ghosts = gui.add_checkbox("ghost all trajectories", False)
        with gui.add_folder("Layers"):
            self.layer = {
                name: gui.add_checkbox(name, True) for name in ("nodes", "region edges", "trajectory", "scan", "grid", "labels")
            }
        self.time = gui.add_slider("time (nodes)", min=0, max=1, step=1, initial_value=1)
        self.follow = gui.add_checkbox("follow live", True)
        for handle in (self.particle, self.ghosts, self.time, self.follow, *self.layer.values()):
            handle.on_update(lambda _event: None if self._setting else self.redraw())
        self.server.scene.add_frame("/robot", axes_length=0.6, axes_radius=0.04)
        live.listeners.append(self._on_applied)
        self.redraw()

    def _on_applied(self, live: LiveSession) -> None:
        # The scene changes with nodes only (the current scan is the newest node's): skip other bursts.
        if live.node_count == self._drawn_nodes:
            return
        self.redraw(enqueued=live.last_batch_enqueued, applied=live.last_batch_applied)

    def redraw(self, *, enqueued: float | None = None, applied: float | None = None) -> None:
        with self._lock:
            choice = self.particle.value
            particle = None if choice == "ML" else int(choice)
            total = self.live.node_count
            upto = None if self.follow.value else int(self.time.value)
            # The grid is the costly part: redrawn every 10 nodes, or when replaying a past time.
            want_grid = self.layer["grid"].value and total and total != self._grid_nodes and (
                self._grid_nodes < 0 or total - self._grid_nodes >= 10 or upto is not None
            )
            state, grid = self.live.query(scene_state, particle, upto, 0.1 if want_grid else None, fresh=False)
            if grid is not None:
                self._grid_nodes = total
            total = state.n_total
            self._draw(state, grid, total)
            self._drawn_nodes = total
            self.updates += 1
            now = time.perf_counter()
            if enqueued is not None and applied is not None:
                self.lags.append(now - applied)
                self.ingest_lags.append(now - enqueued)

    def _draw(self, s: SceneState, grid: tuple[np.ndarray, np.ndarray] | None, total: int) -> None:
        scene = self.server.scene
        show = {k: v.value for k, v in self.layer.items()}
        with self.server.atomic():
            if self.follow.value and total > 1:
                self._setting = True
                try:
                    self.time.max = total
                    self.time.value = total
                finally:
                    self._setting = False
            colours = np.array([region_colour(int(r)) for r in s.regions]).reshape(-1, 3)
            # The client rejects empty colour buffers: an empty layer is one hidden point instead.
            nodes, shown = (s.nodes, show["nodes"]) if len(s.nodes) else (np.zeros((1, 3)), False)
            colours = colours if len(s.nodes) else np.zeros((1, 3))
            scene.add_point_cloud("/nodes", nodes.astype(np.float32), colours, point_size=0.15,
                                  point_shape="circle", precision="float32", visible=shown)  # fmt: skip
            self._segments("/region_edges", s.edges, (40, 40, 40), 0.06, show["region edges"])
            self._segments("/trajectory", _path_segments(s.nodes[:, :2], Z_NODES), (30, 90, 200), 0.04, show["trajectory"])
            ghosts = [_path_segments(g, 0.02) for g in s.ghosts] if self.ghosts.value else []
            ghost = np.concatenate(ghosts) if ghosts else np.zeros((0, 2, 3))
            self._segments("/ghosts", ghost, (170, 170, 170), 0.02, True)
            scan, shown = (s.scan, show["scan"]) if len(s.scan) else (np.zeros((1, 3)), False)
            scene.add_point_cloud("/scan", scan.astype(np.float32), (220, 30, 30), point_size=0.06,
                                  precision="float32", visible=shown)  # fmt: skip
            x, y, th = (float(v) for v in s.pose)
            self.server.scene.add_frame("/robot", axes_length=0.6, axes_radius=0.04, position=(x, y, 0.1),
                                        wxyz=(np.cos(th / 2), 0.0, 0.0, np.sin(th / 2)))  # fmt: skip
            seen = set()
            for r, c, text in s.labels:
                seen.add(r)
                self._labels[r] = scene.add_label(f"/labels/r{r}", text, position=(float(c[0]), float(c[1]), 0.6),
                                                  visible=show["labels"])  # fmt: skip
            for r in list(self._labels):
                if r not in seen:
                    self._labels.pop(r).remove()
            if grid is not None:
                img, origin = grid
                h, w = img.shape
                rgb = np.repeat(img[:, :, None], 3, axis=2)
                scene.add_image("/grid", rgb, render_width=w * 0.1, render_height=h * 0.1, format="png",
                                position=(origin[0] + w * 0.05, origin[1] + h * 0.05, Z_GRID), visible=show["grid"])  # fmt: skip

    def _segments(self, name: str, segs: np.ndarray, colour: tuple[int, int, int], thickness: float, visible: bool) -> None:
        if not len(segs):
            segs, visible = np.zeros((1, 2, 3)), False
        self.server.scene.add_line_segments(name, segs, colour, thickness=thickness, visible=visible)

    def close(self) -> None:
        if self._on_applied in self.live.listeners:
            self.live.listeners.remove(self._on_applied)
        self.server.stop()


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


class ViewerPool(KeyedViewers["SessionViewer"]):
    """Viewers started on demand, one per session, stopped with the session or the server."""

    def __init__(self, registry: SessionRegistry, *, host: str = "127.0.0.1") -> None:
        super().__init__()
        self.registry = registry
        self.host = host
        registry.on_delete.append(self.stop)
        registry.on_unload.append(self.stop)
        registry.keep_loaded.append(self.watched)

    def get(self, live: LiveSession) -> SessionViewer:
        with self._lock:
            v = self._viewers.get(live.row.id)
            if v is None:
                v = self._viewers[live.row.id] = SessionViewer(live, host=self.host)
            return v

    def watched(self, session_id: str) -> bool:
        """True while someone has the session's viewer open (the registry keeps such a session loaded).

        Called under the registry's lock, so it does not take the pool's (held while a viewer starts)."""
        v = self._viewers.get(session_id)
        return v is not None and bool(v.server.get_clients())

    def stop(self, session_id: str) -> None:
        with self._lock:
            v = self._viewers.pop(session_id, None)
        if v is not None:
            v.close()
