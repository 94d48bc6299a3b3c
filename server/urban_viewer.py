"""A viser viewer of a finished community job: the route coloured by community, the similarity
matrix as an image (Urban-paper Fig. 3) and per-community thumbnails of colourised label frames.

The same mechanism as the session viewers (:mod:`server.viewer`): a viser server bound to ``127.0.0.1``
on a port the OS picks, run in the viewer host (:mod:`server.viewer_host`: its own network namespace)
and reached only through the authenticated proxy (:mod:`server.routes.jobs`). The scene is static, drawn
once from the job's files (:mod:`mapping.urban.result_files`), so no redraw machinery is needed.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from mapping.urban.figures import community_colours
from mapping.urban.result_files import SIMILARITY_PNG, THUMBS, ResultLayout


def camera_clip(span: float) -> tuple[float, float]:
    """(near, far) clip planes for a scene ``span`` metres across seen from about 1.4 spans away."""
    return max(0.01, span / 10_000.0), max(1000.0, 20.0 * span)


def _read_rgb(path: Path) -> np.ndarray | None:
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    return None if img is None else cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


class CommunityViewer:
    """The viser server of one community job's result folder."""

    def __init__(self, folder: Path, *, job_id: str, host: str = "127.0.0.1") -> None:
        import viser

        self.folder = folder
        layout = ResultLayout.load(folder)
        self.server = viser.ViserServer(host=host, port=0, label=f"semmap communities {job_id}", verbose=False)
        self.port = int(self.server.get_port())
        scene, gui = self.server.scene, self.server.gui
        xy = layout.xy
        n = len(xy)
        colours = community_colours(layout.membership)
        span = float(np.ptp(xy, axis=0).max()) if n > 1 else 1.0
        n_comm = int(layout.membership.max()) + 1 if n else 0
        # float32: viser's float16 default rounds coordinates of a km-long drive to metres.
        points = np.column_stack([xy, np.zeros(n)]).astype(np.float32)
        self.handles: dict[str, Any] = {}  # scene name -> handle (read back by the tests)
        self.handles["/route/frames"] = scene.add_point_cloud(
            "/route/frames", points, colours, point_size=max(span / 250.0, 0.05), point_shape="circle",
            precision="float32",
        )  # fmt: skip
        if n > 1:
            segs = np.stack([points[:-1], points[1:]], axis=1)
            seg_colours = np.repeat(colours[:-1, None, :], 2, axis=1)
            self.handles["/route/path"] = scene.add_line_segments(
                "/route/path", segs, seg_colours, thickness=max(span / 600.0, 0.02)
            )
        # Start every client above the whole route (viser's default camera sits a few metres from the
        # origin, inside the points of a km-long drive), looking down at its centre.
        centre = (xy.min(axis=0) + xy.max(axis=0)) / 2 if n else np.zeros(2)
        camera = self.server.initial_camera
        camera.look_at = (float(centre[0]), float(centre[1]), 0.0)
        camera.position = (float(centre[0]), float(centre[1]) - 0.6 * span, 1.2 * span)
        # viser's default far plane is 1 km: the camera of a longer drive sits beyond it and the scene comes
        # up empty. Clip planes follow the route's size instead (near scaled too, for depth precision).
        near, far = camera_clip(span)
        camera.near, camera.far = near, far
        where = "route poses" if layout.from_poses else "no poses: frames laid out along their index"
        gui.add_markdown(f"**{n} frames, {n_comm} communities** ({where}). Colour = community.")
        sim = _read_rgb(folder / SIMILARITY_PNG)
        if sim is not None:
            gui.add_image(sim, label="similarity matrix (time order, Fig. 3)", format="png")
            # Also a textured plane beside the route, as large as the route's extent.
            lo, hi = xy.min(axis=0), xy.max(axis=0)
            side = max(span, 1.0) * 0.8
            self.handles["/similarity"] = scene.add_image("/similarity", sim, render_width=side, render_height=side, format="png",
                            position=(float(hi[0]) + 0.6 * side, float((lo[1] + hi[1]) / 2), 0.0))  # fmt: skip
        thumbs_file = folder / THUMBS
        listing = json.loads(thumbs_file.read_text()) if thumbs_file.exists() else {}
        self.thumbnails: dict[int, int] = {}
        for c in range(n_comm):
            size = int(np.count_nonzero(layout.membership == c))
            r, g, b = (int(v) for v in community_colours(np.array([c]))[0])
            with gui.add_folder(f"community {c} ({size} frames)", expand_by_default=c < 2):
                gui.add_markdown(f"<span style='color: rgb({r},{g},{b})'>■■■</span> community {c}")
                for t in listing.get(str(c), []):
                    img = _read_rgb(folder / str(t["file"]))
                    if img is not None:
                        gui.add_image(img, label=f"frame {t['frame']}", format="png")
                        self.thumbnails[c] = self.thumbnails.get(c, 0) + 1

    def close(self) -> None:
        self.server.stop()
