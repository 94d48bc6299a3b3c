"""The community viewer's 3D scene after a community job: the route's objects are in the scene and inside the
initial camera's clip range (viser's default 1 km far plane left a 1.2 km drive's scene empty), and a real
Chromium render of it is not blank."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from test_tour_page_browser import CHROMIUM

# WebGL in headless Chromium without a GPU: SwiftShader (the suite's ARGS turn the GPU process off).
GL_ARGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync"]  # fmt: skip


@pytest.fixture(scope="module")
def job_result(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The result folder of a community job over a simulated 1.2 km drive with poses (what the job writes)."""
    from mapping.config import UrbanConfig
    from mapping.urban.pipeline import run_communities
    from mapping.urban.result_files import INDEX, write_result_files
    from mapping.urban.route import read_route
    from mapping.urban.synthetic_route import simulate_route

    tmp = tmp_path_factory.mktemp("community")
    root = tmp / "route"
    simulate_route(root, rng=np.random.default_rng(1), n_frames=90, n_areas=3, width=160, height=120)
    out = tmp / "res"
    out.mkdir()
    res = run_communities(root, settings=UrbanConfig(workers=1, resolution=1.0), index_out=out / INDEX)
    write_result_files(out, read_route(root), res.confidence or {})
    return out


def test_scene_holds_the_route_inside_the_initial_camera_range(job_result: Path) -> None:
    from mapping.urban.figures import community_colours
    from mapping.urban.result_files import ResultLayout
    from server.urban_viewer import CommunityViewer

    layout = ResultLayout.load(job_result)
    assert layout.from_poses and np.ptp(layout.xy, axis=0).max() > 1000.0  # longer than viser's default far plane
    viewer = CommunityViewer(job_result, job_id="test")
    try:
        frames = viewer.handles["/route/frames"]
        pts = np.asarray(frames.points, dtype=float)
        np.testing.assert_allclose(pts[:, :2], layout.xy, atol=1e-3)
        assert (np.asarray(frames.colors) == community_colours(layout.membership)).all()
        segs = np.asarray(viewer.handles["/route/path"].points)
        assert segs.shape == (len(layout.xy) - 1, 2, 3)
        assert "/similarity" in viewer.handles
        cam = viewer.server.initial_camera
        d = np.linalg.norm(pts - np.asarray(cam.position, dtype=float), axis=1)
        assert cam.near < d.min() and d.max() < cam.far, (cam.near, d.min(), d.max(), cam.far)
    finally:
        viewer.close()


@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (scripts/test.sh installs it)")
def test_scene_renders_the_route_in_chromium(job_result: Path, tmp_path: Path) -> None:
    from playwright.sync_api import expect, sync_playwright

    from mapping.urban.figures import community_colours
    from mapping.urban.result_files import ResultLayout
    from server.urban_viewer import CommunityViewer

    layout = ResultLayout.load(job_result)
    colours = np.unique(community_colours(layout.membership), axis=0).astype(int)
    viewer = CommunityViewer(job_result, job_id="test")
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=GL_ARGS, headless=True)
            try:
                page = browser.new_page(viewport={"width": 1600, "height": 700})
                page.goto(f"http://127.0.0.1:{viewer.port}/")  # the viser client itself (loopback, no proxy)
                expect(page.get_by_text("communities").first).to_be_visible()
                canvas = page.locator("canvas").first
                expect(canvas).to_be_visible()
                shot = tmp_path / "scene.png"
                found = 0
                for _ in range(60):  # bounded: the client draws once the scene's messages arrive
                    page.wait_for_timeout(500)
                    canvas.screenshot(path=str(shot))
                    img = cv2.cvtColor(cv2.imread(str(shot), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB).astype(int)
                    # The 3D view only: not the GUI panel on the right (colour swatches), the axes gizmo at the
                    # bottom left (red/green/blue) or the notice at the top left.
                    h, w = img.shape[:2]
                    left = img[h // 4 : 3 * h // 4, 100 : w - 400]
                    near_colour = [(np.abs(left - c).max(axis=2) <= 40).sum() for c in colours]
                    found = sum(1 for k in near_colour if k >= 5)
                    if found == len(colours):
                        break
                assert found == len(colours), f"{found} of {len(colours)} community colours drawn in the 3D view"
            finally:
                browser.close()
    finally:
        viewer.close()
