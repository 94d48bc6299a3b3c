"""What the viewer draws, read back from viser's server-side scene: the occupancy texture lies under the ML
particle's scan endpoints (no mirror, no transpose) on an asymmetric floor, and each browser has its own
layer toggles and particle choice."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree
from test_community_viewer_scene import GL_ARGS
from test_tour_page_browser import CHROMIUM
from viewer_helpers import in_process_session, l_tour, viser_client, wait_for

from mapping.geometry import transform_points


def _quat_matrix(wxyz: np.ndarray) -> np.ndarray:
    w, x, y, z = (float(v) for v in wxyz)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


def placed_pixels(handle, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """(rows, cols) of the image pixel drawn at world points ``xy`` (N, 2) by a viser ``ImageHandle``.

    viser's client (``ViserImage``) draws a ``render_width`` x ``render_height`` plane centred on the node's
    frame, rotated by pi about local x; three.js maps the texture's top row to the plane's +y, so after the
    rotation image row 0 lies at local -y and column 0 at local -x.
    """
    img = np.asarray(handle.image)
    rows, cols = img.shape[:2]
    pts = np.column_stack([xy, np.full(len(xy), float(handle.position[2]))])
    local = (pts - np.asarray(handle.position)) @ _quat_matrix(np.asarray(handle.wxyz))  # R^T (p - t)
    c = np.floor((local[:, 0] / handle.render_width + 0.5) * cols).astype(int)
    r = np.floor((local[:, 1] / handle.render_height + 0.5) * rows).astype(int)
    return r, c


def test_grid_texture_lies_under_the_scan_endpoints_of_an_asymmetric_floor(tmp_path: Path) -> None:
    from server.viewer import SessionViewer

    with in_process_session(tmp_path, l_tour()) as live:
        viewer = SessionViewer(live)
        try:
            # The shared scene: what every browser at the default controls sees.
            handle = viewer.shared.handles["/grid"]
            mapper = live.host._core.mapper  # noqa: SLF001 (the in-process host of this test)
            ml = mapper.ml_particle()
            ends = np.vstack([transform_points(ml.est[n.id], n.points) for n in mapper.nodes if len(n.points)])
            img = np.asarray(handle.image)[:, :, 0]
            rows, cols = img.shape
            assert cols * 0.1 > 1.5 * rows * 0.1 > 0  # the texture itself is far from square (16 x 9 m floor)
            r, c = placed_pixels(handle, ends)
            inside = (r >= 1) & (r < rows - 1) & (c >= 1) & (c < cols - 1)
            assert inside.mean() > 0.99
            r, c = r[inside], c[inside]
            # An endpoint counts as drawn on an occupied cell when its pixel or a neighbour is black.
            near = np.min([img[r + dr, c + dc] for dr in (-1, 0, 1) for dc in (-1, 0, 1)], axis=0)
            on_wall = float((near < 128).mean())
            assert on_wall > 0.95, f"only {on_wall:.0%} of the ML particle's scan endpoints fall on occupied texels"
            # And the other way: every occupied texel's centre is near an endpoint.
            occ_r, occ_c = np.nonzero(img < 128)
            centres = np.column_stack([(occ_c + 0.5) / cols - 0.5, (occ_r + 0.5) / rows - 0.5, np.zeros(len(occ_r))])
            centres[:, 0] *= handle.render_width
            centres[:, 1] *= handle.render_height
            world = centres @ _quat_matrix(np.asarray(handle.wxyz)).T + np.asarray(handle.position)
            d, _ = cKDTree(ends).query(world[:, :2])
            assert float((d < 0.15).mean()) > 0.95
        finally:
            viewer.close()


def test_each_client_has_its_own_layers_and_particle(tmp_path: Path) -> None:
    from server.viewer import SessionViewer

    with in_process_session(tmp_path, l_tour()) as live:
        viewer = SessionViewer(live)
        try:
            with viser_client(viewer.port), viser_client(viewer.port):
                views = wait_for(lambda: list(viewer.views.values()) if len(viewer.views) == 2 else None, "two views")
                a, b = views
                assert a.painter is None and b.painter is None  # both at the defaults: the shared scene
                shared = viewer.shared.handles
                mapper = live.host._core.mapper  # noqa: SLF001
                # One user's toggles go through that user's GUI handles (a browser's update sets the same value).
                a.layer["grid"].value = False
                a.layer["nodes"].value = False
                a.follow.value = False
                a.particle.value = "1"
                a.time.value = 5
                own = a.painter.handles  # A's own scene, in A's client scope: it shadows the shared nodes for A
                assert own["/grid"].visible is False and own["/nodes"].visible is False
                np.testing.assert_allclose(np.asarray(own["/nodes"].points)[:, :2], mapper.particles[1].est[:5, :2], atol=1e-5)
                # B still sees the shared scene, untouched: every layer on, the ML particle, all nodes.
                assert b.painter is None and b.follow.value is True and b.particle.value == "ML"
                assert b.layer["grid"].value is True and shared["/grid"].visible is True and shared["/nodes"].visible is True
                ml = mapper.ml_particle()
                n = len(mapper.nodes)
                np.testing.assert_allclose(np.asarray(shared["/nodes"].points)[:, :2], ml.est[:n, :2], atol=1e-5)
                # Labels of shared regions A's particle does not have are hidden in A's scope.
                assert set(viewer.shared.labels) <= set(a.painter.labels)
                # Back at the defaults, A's own scene is removed and A sees the shared one again.
                a.particle.value = "ML"
                a.follow.value = True
                a.layer["grid"].value = True
                a.layer["nodes"].value = True
                assert a.painter is None
        finally:
            viewer.close()


ROBOT_AXIS_PX = 300  # more red pixels than the robot's x axis (0.6 m long, 0.08 m thick from 14 m up) draws


@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (scripts/test.sh installs it)")
def test_grid_render_puts_the_scan_on_the_walls(tmp_path: Path) -> None:
    """Rendered from above in Chromium (SwiftShader WebGL): the latest scan's red points lie on black wall
    texels of the grid, not on free or unknown ones (a mirrored texture puts them in the grey)."""
    from playwright.sync_api import sync_playwright

    from server.viewer import SessionViewer

    with in_process_session(tmp_path, l_tour()) as live:
        viewer = SessionViewer(live)
        try:
            mapper = live.host._core.mapper  # noqa: SLF001
            ml = mapper.ml_particle()
            ends = np.vstack([transform_points(ml.est[n.id], n.points) for n in mapper.nodes if len(n.points)])
            centre = (ends.min(axis=0) + ends.max(axis=0)) / 2
            cam = viewer.server.initial_camera
            cam.look_at = (float(centre[0]), float(centre[1]), 0.0)
            cam.position = (float(centre[0]), float(centre[1]) - 0.01, 14.0)
            with sync_playwright() as pw:
                browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=GL_ARGS, headless=True)
                try:
                    page = browser.new_page(viewport={"width": 1600, "height": 900})
                    page.goto(f"http://127.0.0.1:{viewer.port}/")
                    view = wait_for(lambda: next(iter(viewer.views.values()), None), "the browser's view")
                    wait_for(lambda: viewer.shared.handles.get("/grid"), "the grid drawn")
                    for name in ("nodes", "region edges", "trajectory", "labels", "pies", "scale bar"):
                        view.layer[name].value = False
                    shot = tmp_path / "grid.png"

                    def view_pixels() -> np.ndarray:
                        page.screenshot(path=str(shot), timeout=180_000)  # a busy machine renders SwiftShader slowly
                        img = cv2.cvtColor(cv2.imread(str(shot), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB).astype(int)
                        return img[150:-120, 100:-420]  # the 3D view only (not the GUI, notice or axes gizmo)

                    def reds(img: np.ndarray) -> np.ndarray:
                        return np.abs(img - np.array([220, 30, 30])).max(axis=2) <= 40

                    def settled(ready) -> np.ndarray | None:  # type: ignore[no-untyped-def]
                        """The first picture that meets ``ready`` and equals the one taken 0.5 s before it (on a
                        loaded machine the texture, the camera or a toggle can still be arriving)."""
                        last = None
                        for _ in range(120):  # bounded: the client draws once the scene's messages arrive
                            page.wait_for_timeout(500)
                            img = view_pixels()
                            if ready(img) and last is not None and np.array_equal(img, last):
                                return img
                            last = img
                        return None

                    def drawn(img: np.ndarray) -> bool:
                        return bool(reds(img).sum() >= 50 and (img.max(axis=2) < 90).sum() >= 200)

                    first = settled(drawn)
                    assert first is not None, "the scan and the grid were not rendered"
                    # The two pictures compared differ by the scan toggle alone: the grid-only one is taken after
                    # every toggle above (the client applies them in order), the scan one after it. A picture taken
                    # before the toggles arrived would still show red category pies and count them as scan points.
                    view.layer["scan"].value = False
                    grid_only = settled(lambda img: (img.max(axis=2) < 90).sum() >= 200 and reds(img).sum() < ROBOT_AXIS_PX)
                    assert grid_only is not None, "the scan layer did not hide"
                    view.layer["scan"].value = True
                    with_scan = settled(lambda img: drawn(img) and reds(img).sum() >= reds(grid_only).sum() + 50)
                    assert with_scan is not None, "the scan layer did not come back"
                    scan_px = reds(with_scan) & ~reds(grid_only)  # the robot's red axis is in both
                    dark = (grid_only.max(axis=2) < 90).astype(np.uint8)
                    # Within about a texel (0.1 m, 4 px from 14 m up): an endpoint and its cell's centre differ by up
                    # to half a texel, a point is drawn 0.06 m wide, and the scan floats 0.11 m above the grid
                    # (up to 0.06 m of parallax at the floor's far end).
                    near_dark = cv2.dilate(dark, np.ones((11, 11), np.uint8)) > 0
                    on_wall = float(near_dark[scan_px].mean())
                    assert on_wall > 0.9, f"{on_wall:.0%} of the rendered scan's pixels lie next to wall texels"
                finally:
                    browser.close()
        finally:
            viewer.close()
