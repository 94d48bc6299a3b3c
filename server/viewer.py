"""A live viser viewer per session: the ML particle's semantic graph, redrawn after each applied burst.

Each viewer binds ``127.0.0.1`` on a port the OS picks (``port=0``: viser would otherwise
silently move to the next free port). The server runs it in the viewer host, a child process in a
network namespace of its own (:mod:`server.viewer_host`), reached only through the authenticated
proxy (:mod:`server.routes.viewer`); the tests also run one in their own process. The default view is drawn once into the shared scene; each
browser has its own controls (``client.gui``) and, once it changes one, its own scene
(``client.scene``, :class:`ClientView`). Redraws run after each applied burst, batched in
``atomic()`` so a client never sees half of one. Points use ``precision="float32"`` (viser's float16 default rounds
metre coordinates to centimetres at 20 m).
"""

from __future__ import annotations

import colorsys
import threading
import time
from collections.abc import Callable, Collection
from typing import Any, NamedTuple, Protocol

import numpy as np

from server.scene import PIE_RADIUS, Z_GRID, Z_NODES, SceneState, category_colour, category_meshes, readable, scene_state


class ViewedSession(Protocol):
    """What a viewer reads of a session: a :class:`server.live_session.LiveSession`, or in the viewer host a
    :class:`server.viewer_child.RemoteSession` that asks the web process."""

    row: Any  # the session's row: ``id`` and ``particles``
    node_count: int
    last_batch_enqueued: float  # perf_counter of the oldest record of the latest applied burst
    last_batch_applied: float  # perf_counter when that burst had been applied
    listeners: list[Callable[[Any], None]]  # called after each applied burst

    def query(self, fn: Callable[..., Any], *args: Any, fresh: bool = True) -> Any: ...


def region_colour(region: int) -> tuple[float, float, float]:
    """A stable, well-spread colour per region id (golden-ratio hues)."""
    return colorsys.hsv_to_rgb((region * 0.618033988749895) % 1.0, 0.75, 0.95)


def _path_segments(xy: np.ndarray, z: float) -> np.ndarray:
    if len(xy) < 2:
        return np.zeros((0, 2, 3))
    a = np.column_stack([xy[:-1], np.full(len(xy) - 1, z)])
    b = np.column_stack([xy[1:], np.full(len(xy) - 1, z)])
    return np.stack([a, b], axis=1)


EDGE_COLOUR, EDGE_THICKNESS = (70, 70, 70), 0.02  # region edges: thin dark arcs (world metres)


def ghost_colour(relative: float) -> tuple[int, int, int]:
    """A ghost trajectory's grey: the heaviest particle (``relative`` = weight / the largest weight = 1) darkest."""
    g = int(round(215 - 165 * min(1.0, max(0.0, relative))))
    return (g, g, g)


def _rgb(colour: Any) -> np.ndarray:
    """A colour (a tuple) or colours (an array: floats in [0, 1] or integers) as viser stores them, uint8 (an
    in-place update casts without scaling)."""
    colour = np.asarray(colour)
    if colour.dtype.kind == "f":
        colour = np.rint(np.clip(colour, 0.0, 1.0) * 255)
    return colour.astype(np.uint8)


GRID_RESOLUTION = 0.1  # metres per cell of the viewer's ground texture (the costly part of a redraw)
LAYERS = ("nodes", "region edges", "trajectory", "scan", "all scans", "grid", "labels", "pies", "scale bar")
#: Layers on by default: all but "all scans" (every node's scan, up to ``server.scene.ALL_SCANS_MAX_POINTS`` points,
#: extracted and sent only while a view shows it).
DEFAULT_LAYERS = tuple(name != "all scans" for name in LAYERS)


def grid_rgb(img: np.ndarray) -> np.ndarray:
    """An occupancy image (row 0 = top = largest y, nav2 convention) as the RGB texture viser places.

    viser draws an image on a plane rotated by pi about its x axis with the texture's top row at
    local -y (``ViserImage`` in viser's client), so image row 0 must hold the *smallest* y: the
    rows are flipped back here. Placed with the map's rows on top, the grid would be mirrored in y
    against the nodes, trajectory and scans.
    """
    return np.repeat(img[::-1, :, None], 3, axis=2)


def _handle_class(kind: str) -> type:
    """The viser handle class ``scene.add_{kind}`` returns (viser imported here: only the viewer host needs it)."""
    import viser

    return {"point_cloud": viser.PointCloudHandle, "line_segments": viser.LineSegmentsHandle,
            "frame": viser.FrameHandle, "mesh_simple": viser.MeshHandle, "label": viser.LabelHandle}[kind]  # fmt: skip


class Choice(NamedTuple):
    """What one view shows: the particle (None = ML), the last node (None = all, following live), ghosts, layers."""

    particle: int | None = None
    upto: int | None = None
    ghosts: bool = False
    layers: tuple[bool, ...] = DEFAULT_LAYERS


DEFAULT = Choice()


class Painter:
    """The drawn objects of one scene scope: the shared ``server.scene`` or one client's ``client.scene``."""

    def __init__(self, scene: Any, atomic: Any) -> None:
        self.scene = scene
        self.atomic = atomic
        self.handles: dict[str, Any] = {}  # scene name -> handle (read back by the tests)
        self.labels: dict[int, Any] = {}
        self.pies = 0  # category meshes drawn, ``/pies/c{j}`` for j below this
        self.ghost_labels: dict[int, Any] = {}  # particle index -> its ghost's weight label
        self.grid_nodes = -1
        self.grid_key: tuple[int | None, int | None] | None = None  # (particle, upto) of the grid drawn
        self.handles["/robot"] = scene.add_frame("/robot", axes_length=0.6, axes_radius=0.04)

    def wants_grid(self, choice: Choice, total: int) -> bool:
        # The grid is the costly part: redrawn every 10 nodes, or when the particle or the time shown changes.
        if not choice.layers[LAYERS.index("grid")] or not total:
            return False
        if self.grid_key != (choice.particle, choice.upto):
            return True
        return choice.upto is None and total != self.grid_nodes and (self.grid_nodes < 0 or total - self.grid_nodes >= 10)

    def draw(self, s: SceneState, grid: tuple[np.ndarray, np.ndarray] | None, choice: Choice,
             shadow: Collection[int] = (), shadow_pies: int = 0) -> None:  # fmt: skip
        """Draw ``s``; ``shadow``: regions of the shared scene whose labels this (client) scope must hide,
        ``shadow_pies``: the shared scene's number of category meshes (hidden here when this scope has fewer)."""
        scene, h = self.scene, self.handles
        show = dict(zip(LAYERS, choice.layers))
        with self.atomic():
            colours = np.array([region_colour(int(r)) for r in s.regions]).reshape(-1, 3)
            # The client rejects empty colour buffers: an empty layer is one hidden point instead.
            nodes, shown = (s.nodes, show["nodes"]) if len(s.nodes) else (np.zeros((1, 3)), False)
            colours = colours if len(s.nodes) else np.zeros((1, 3))
            self._put("/nodes", "point_cloud", {"point_size": 0.15, "point_shape": "circle", "precision": "float32"},
                      points=nodes.astype(np.float32), colors=_rgb(colours), visible=shown)  # fmt: skip
            self._segments("/region_edges", s.edges, EDGE_COLOUR, EDGE_THICKNESS, show["region edges"])
            self._segments("/trajectory", _path_segments(s.nodes[:, :2], Z_NODES), (30, 90, 200), 0.04, show["trajectory"])
            self._ghosts(s if choice.ghosts else None)
            scan, shown = (s.scan, show["scan"]) if len(s.scan) else (np.zeros((1, 3)), False)
            self._put("/scan", "point_cloud", {"point_size": 0.06, "precision": "float32"},
                      points=scan.astype(np.float32), colors=_rgb((220, 30, 30)), visible=shown)  # fmt: skip
            every, shown = (s.all_scans, show["all scans"]) if len(s.all_scans) else (np.zeros((1, 3)), False)
            self._put("/all_scans", "point_cloud", {"point_size": 0.03, "precision": "float32"},
                      points=every.astype(np.float32), colors=_rgb((90, 90, 90)), visible=shown)  # fmt: skip
            x, y, th = (float(v) for v in s.pose)
            self._put("/robot", "frame", {"axes_length": 0.6, "axes_radius": 0.04}, position=(x, y, 0.1),
                      wxyz=(np.cos(th / 2), 0.0, 0.0, np.sin(th / 2)))  # fmt: skip
            # One mesh per category: its wedges in every region's pie, flat on the ground (seen from both sides).
            meshes = category_meshes(s.pies, len(s.categories))
            for j in range(max(len(meshes), self.pies, shadow_pies)):
                verts, faces = meshes[j] if j < len(meshes) else (np.zeros((0, 3)), np.zeros((0, 3), int))
                shown = show["pies"] and len(faces) > 0
                if not len(faces):  # the client rejects empty buffers: one hidden degenerate triangle
                    verts, faces = np.zeros((3, 3)), np.array([[0, 1, 2]])
                fixed = {"color": category_colour(j), "side": "double", "flat_shading": True, "cast_shadow": False,
                         "receive_shadow": False}  # fmt: skip
                self._put(f"/pies/c{j}", "mesh_simple", fixed, vertices=verts.astype(np.float32),
                          faces=faces.astype(np.uint32), visible=shown)  # fmt: skip
            self.pies = max(len(meshes), self.pies, shadow_pies)
            bar, shown = (s.scale_bar, show["scale bar"]) if len(s.scale_bar) else (np.zeros((1, 2, 3)), False)
            self._put("/scale_bar", "line_segments", {"thickness": 0.05}, points=bar.astype(np.float32),
                      colors=_rgb((20, 20, 20)), visible=shown)  # fmt: skip
            self._put("/scale_text", "label", {"anchor": "top-center"}, text="5 m (ticks 1 m)",
                      position=tuple(s.scale_at), visible=shown)  # fmt: skip
            seen = set()
            for r, c, text in s.labels:
                seen.add(r)
                # Beside its pie, not over it: the client draws a label under any mesh drawn across it.
                self._put(f"/labels/r{r}", "label", {"anchor": "top-center"}, store=self.labels, key=r, text=text,
                          visible=show["labels"], position=(float(c[0]), float(c[1]) - PIE_RADIUS - 0.1, Z_NODES))  # fmt: skip
            for r in sorted(set(shadow) - seen):  # a client scope hides what it does not draw itself
                seen.add(r)
                self._put(f"/labels/r{r}", "label", {}, store=self.labels, key=r, text="", visible=False)
            for r in list(self.labels):
                if r not in seen:
                    self.labels.pop(r).remove()
            if grid is not None:
                self.draw_grid(grid, show["grid"])
            elif "/grid" in h:
                h["/grid"].visible = show["grid"]
            else:  # no grid drawn yet: a hidden node of the name (in a client scope, it hides the shared grid)
                h["/grid"] = scene.add_frame("/grid", show_axes=False, visible=False)

    def draw_grid(self, grid: tuple[np.ndarray, np.ndarray], visible: bool) -> None:
        """Place the occupancy image ``grid`` (image, lower-left origin) as the ground texture."""
        img, origin = grid
        rows, cols = img.shape
        wide, high = cols * GRID_RESOLUTION, rows * GRID_RESOLUTION
        with self.atomic():
            self.handles["/grid"] = self.scene.add_image("/grid", grid_rgb(img), render_width=wide, render_height=high,
                                                         format="png", visible=visible,
                                                         position=(origin[0] + wide / 2, origin[1] + high / 2, Z_GRID))  # fmt: skip

    def _put(self, name: str, kind: str, fixed: dict[str, Any], *, store: dict[Any, Any] | None = None,
             key: Any = None, **props: Any) -> Any:  # fmt: skip
        """The scene node ``name``: its handle updated in place when there is one of this ``kind`` (viser sends only
        the props that changed), else added with ``fixed`` and ``props`` (``scene.add_{kind}``). Updating matters:
        viser evaluates a handle's type hints when it is made, about 7 ms a handle, most of a redraw otherwise.
        Kept in ``store[key]`` (default: ``handles[name]``)."""
        store, key = (self.handles, name) if store is None else (store, key)
        h = store.get(key)
        if isinstance(h, _handle_class(kind)) and not h._impl.removed:  # noqa: SLF001 (viser's own flag)
            for prop, value in props.items():
                setattr(h, prop, value)
        else:
            h = getattr(self.scene, f"add_{kind}")(name, **fixed, **props)
        store[key] = h
        return h

    def _segments(self, name: str, segs: np.ndarray, colour: Any, thickness: float, visible: bool) -> None:
        if not len(segs):
            segs, colour, visible = np.zeros((1, 2, 3)), (0, 0, 0), False
        self._put(name, "line_segments", {}, points=segs.astype(np.float32), colors=_rgb(colour), thickness=thickness,
                  visible=visible)  # fmt: skip

    def _ghosts(self, s: SceneState | None) -> None:
        """The other particles' trajectories (``s`` None: hidden), each darker the heavier its weight, labelled
        with its weight at its last node."""
        paths, colours = [], []
        weights = dict(s.ghost_weights) if s is not None else {}
        top = max(weights.values(), default=0.0) or 1.0
        for (i, w), xy in zip(s.ghost_weights if s is not None else (), s.ghosts if s is not None else ()):
            segs = _path_segments(xy, 0.02)
            paths.append(segs)
            colours.append(np.broadcast_to(np.array(ghost_colour(w / top), np.uint8), segs.shape).copy())
            text = f"particle {i} · weight {w:.2f}"
            self._put(f"/ghost_labels/p{i}", "label", {"anchor": "bottom-center"}, store=self.ghost_labels, key=i,
                      text=text, position=(float(xy[-1, 0]), float(xy[-1, 1]), 0.05))  # fmt: skip
        for i in [i for i in self.ghost_labels if i not in weights]:
            self.ghost_labels.pop(i).remove()
        segs = np.concatenate(paths) if paths else np.zeros((0, 2, 3))
        self._segments("/ghosts", segs, np.concatenate(colours) if colours else (0, 0, 0), 0.02, True)

    def remove(self) -> None:
        for handle in [*self.handles.values(), *self.labels.values(), *self.ghost_labels.values()]:
            handle.remove()
        self.handles.clear()
        self.labels.clear()
        self.ghost_labels.clear()


class ClientView:
    """One browser's controls: its own particle, time, ghosts and layer toggles (in ``client.gui``).

    At the defaults (ML particle, follow live, no ghosts, every layer on) the browser sees the shared
    scene, drawn once for every such client. Once it changes a control it gets a :class:`Painter` of its
    own in ``client.scene``, whose nodes shadow the shared ones of the same name for this client only
    (viser's per-client scope); back at the defaults that painter is removed and the shared scene shows
    again. One user's toggle thus changes that user's view only; a reload is a new client.
    """

    def __init__(self, viewer: SessionViewer, client: Any) -> None:
        self.client = client
        self.painter: Painter | None = None
        self.setting = False  # True while we move the slider ourselves (its callback must not redraw)
        gui = client.gui
        particles = viewer.live.row.particles
        with gui.add_folder("Particles"):
            self.particle = gui.add_dropdown("particle", ["ML"] + [str(i) for i in range(particles)], initial_value="ML")
            self.ghosts = gui.add_checkbox("ghost all trajectories", False)
        with gui.add_folder("Layers"):
            self.layer = {name: gui.add_checkbox(name, on) for name, on in zip(LAYERS, DEFAULT_LAYERS)}
        with gui.add_folder("Legend") as self.legend_folder:
            gui.add_markdown("Each region's pie: its category distribution (wedge angle = probability). "
                             "Its label: the region's most likely name, then its most likely category.")
        self.legend: dict[str, Any] = {}  # category -> its colour swatch (disabled RGB control)
        self.time = gui.add_slider("time (nodes)", min=0, max=1, step=1, initial_value=1)
        self.follow = gui.add_checkbox("follow live", True)
        self.status = gui.add_markdown("")  # what the time shown is: live, or the filter's belief at node n
        # Only the slider's own moves are skipped (``setting``): a toggle made meanwhile still redraws.
        self.time.on_update(lambda _event: None if self.setting else viewer.redraw([self]))
        for handle in (self.particle, self.ghosts, self.follow, *self.layer.values()):
            handle.on_update(lambda _event: viewer.redraw([self]))

    def choice(self) -> Choice:
        p = self.particle.value
        return Choice(
            particle=None if p == "ML" else int(p),
            upto=None if self.follow.value else int(self.time.value),
            ghosts=bool(self.ghosts.value),
            layers=tuple(bool(self.layer[name].value) for name in LAYERS),
        )

    def show_legend(self, legend: list[tuple[str, tuple[int, int, int]]]) -> None:
        """Show a swatch for each (category, colour) of ``legend``, in its order; hide the others."""
        used = dict(legend)
        for name, colour in legend:
            if name not in self.legend:
                with self.legend_folder:
                    self.legend[name] = self.client.gui.add_rgb(readable(name), colour, disabled=True)
        for name, handle in self.legend.items():
            handle.visible = name in used

    def show_status(self, s: SceneState) -> None:
        """Say what the view shows: the live map, or the filter's belief at a past node."""
        regions = len(s.pies)
        if s.past:
            text = (f"**node {s.n_shown} of {s.n_total}**: the filter's belief then, {regions} regions "
                    f"(ML particle {s.particle_id}, weight {s.weight:.2f})")  # fmt: skip
        elif s.n_shown < s.n_total:
            text = f"**node {s.n_shown} of {s.n_total}**: this particle's current estimate, cut at node {s.n_shown}"
        else:
            text = f"**live**: {s.n_total} nodes, {regions} regions"
        if self.status.content != text:
            self.status.content = text

    def follow_slider(self, total: int) -> None:
        if self.follow.value and total > 1:
            self.setting = True
            try:
                self.time.max = total
                self.time.value = total
            finally:
                self.setting = False


class SessionViewer:
    """The viser server of one session: the shared scene (default view) and a :class:`ClientView` per browser."""

    def __init__(self, live: ViewedSession, *, host: str = "127.0.0.1") -> None:
        import viser

        self.live = live
        self.server = viser.ViserServer(host=host, port=0, label=f"semmap session {live.row.id}", verbose=False)
        self.port = int(self.server.get_port())
        self.lags: list[float] = []  # seconds from a burst being applied to its redraw being queued (the grid follows)
        self.ingest_lags: list[float] = []  # seconds from its oldest record being stored to the same
        self.updates = 0
        self.views: dict[int, ClientView] = {}  # by viser client id
        self.shared = Painter(self.server.scene, self.server.atomic)
        self._drawn_nodes = -1
        self._shared_state: SceneState | None = None  # the default view's last scene (its legend for new clients)
        self._lock = threading.RLock()
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        live.listeners.append(self._on_applied)
        self.redraw()

    def _connect(self, client: Any) -> None:
        with self._lock:
            view = ClientView(self, client)
            view.follow_slider(self._drawn_nodes)
            if self._shared_state is not None:
                view.show_legend(self._shared_state.legend)
                view.show_status(self._shared_state)
            self.views[client.client_id] = view  # listed once its controls are set up

    def _disconnect(self, client: Any) -> None:
        with self._lock:
            self.views.pop(client.client_id, None)

    def _on_applied(self, live: ViewedSession) -> None:
        # The scene changes with nodes only (the current scan is the newest node's): skip other bursts.
        if live.node_count == self._drawn_nodes:
            return
        self.redraw(enqueued=live.last_batch_enqueued, applied=live.last_batch_applied)

    def redraw(self, views: list[ClientView] | None = None, *, enqueued: float | None = None,
               applied: float | None = None) -> None:  # fmt: skip
        """Redraw the shared scene and every client's own (``views``: only those clients' own scenes)."""
        with self._lock:
            total = self.live.node_count
            queried: dict[tuple[int | None, int | None, bool, bool], tuple[SceneState, Any]] = {}

            grids: list[tuple[Painter, Choice]] = []  # painters whose grid is redrawn after everything else

            def paint(painter: Painter, choice: Choice, shadow: Collection[int] = (), shadow_pies: int = 0) -> SceneState:
                if painter.wants_grid(choice, total):
                    grids.append((painter, choice))
                every = choice.layers[LAYERS.index("all scans")]
                key = (choice.particle, choice.upto, False, every)
                if key not in queried:
                    queried[key] = self.live.query(scene_state, choice.particle, choice.upto, None, every, fresh=False)
                state, _ = queried[key]
                painter.draw(state, None, choice, shadow, shadow_pies)
                return state

            if views is None:
                self._shared_state = paint(self.shared, DEFAULT)
                total = self._shared_state.n_total
            for view in list(self.views.values()) if views is None else views:
                choice = view.choice()
                view.follow_slider(total)
                if choice == DEFAULT:
                    if view.painter is not None:  # back to the shared scene
                        view.painter.remove()
                        view.painter = None
                    if self._shared_state is not None:
                        view.show_legend(self._shared_state.legend)
                        view.show_status(self._shared_state)
                    continue
                if view.painter is None:
                    view.painter = Painter(view.client.scene, view.client.atomic)
                state = paint(view.painter, choice, set(self.shared.labels), self.shared.pies)
                view.show_legend(state.legend)
                view.show_status(state)
            self._drawn_nodes = total
            self.updates += 1
            now = time.perf_counter()
            if enqueued is not None and applied is not None:
                self.lags.append(now - applied)
                self.ingest_lags.append(now - enqueued)
            # The grid last (a few hundred ms on a large map): the nodes, scan and pies of this burst are sent first.
            for painter, choice in grids:
                key = (choice.particle, choice.upto, True, False)
                if key not in queried:
                    queried[key] = self.live.query(scene_state, choice.particle, choice.upto, GRID_RESOLUTION, False, fresh=False)
                grid = queried[key][1]
                if grid is not None:
                    painter.grid_nodes = total
                    painter.grid_key = (choice.particle, choice.upto)
                    painter.draw_grid(grid, choice.layers[LAYERS.index("grid")])

    def close(self) -> None:
        if self._on_applied in self.live.listeners:
            self.live.listeners.remove(self._on_applied)
        self.server.stop()
