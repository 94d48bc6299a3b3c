"""The page's "Community jobs" panel in a real browser (Playwright driving Debian's chromium, a real server):
start a job from an uploaded route archive → progress to done → result, pictures and viewer; server errors
verbatim; cancel."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from service_helpers import TOKEN, occupy_job_threads, route_archive, wait_for_job
from test_tour_page_browser import ARGS, CHROMIUM

pytestmark = pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (scripts/test.sh installs it)")


@pytest.fixture(scope="module")
def small_route(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A generated drive through two areas (about 60 frames of 160×120 labels) as a ``.tar.gz``."""
    from mapping.urban.synthetic_route import simulate_route

    root = tmp_path_factory.mktemp("route") / "route"
    simulate_route(root, rng=np.random.default_rng(0), n_frames=60, n_areas=2, width=160, height=120)
    path = root.parent / "small-route.tar.gz"
    path.write_bytes(route_archive(root))
    return path


@pytest.fixture(scope="module")
def malformed_route(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A route whose third frame has no time stamp: the job fails naming the file, line and field."""
    from mapping.urban.synthetic_route import simulate_route

    root = tmp_path_factory.mktemp("bad") / "route"
    simulate_route(root, rng=np.random.default_rng(1), n_frames=30, n_areas=2, width=80, height=60)
    lines = [json.loads(x) for x in (root / "frames.jsonl").read_text().splitlines()]
    del lines[2]["t"]
    (root / "frames.jsonl").write_text("".join(json.dumps(r) + "\n" for r in lines))
    path = root.parent / "bad-route.tar.gz"
    path.write_bytes(route_archive(root))
    return path


def _open_page(pw, server):  # type: ignore[no-untyped-def]
    from playwright.sync_api import expect

    browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, headless=True)
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    page.goto(f"{server.base}/#token={TOKEN}")
    expect(page.locator("#community-jobs")).to_be_visible()
    return browser, page


def test_jobs_page_runs_a_job_to_its_result_and_viewer(server, small_route, tmp_path) -> None:
    from playwright.sync_api import expect, sync_playwright

    with sync_playwright() as pw:
        browser, page = _open_page(pw, server)
        try:
            console: list[str] = []
            page.on("console", lambda m: console.append(m.text) if m.type == "error" else None)
            requests: list[str] = []
            page.on("request", lambda r: requests.append(r.url))
            page.set_input_files("#cj-file", str(small_route))
            page.select_option("#cj-algorithm", "louvain")
            page.select_option("#cj-similarity", "sad")
            page.check("#cj-fixed")
            page.fill("#cj-resolution", "0.8")
            page.click("#cj-start")
            item = page.locator("#cj-list li").first
            expect(item.locator(".cj-name")).to_have_text("small-route.tar.gz")
            expect(item).to_have_attribute("data-state", "done", timeout=90_000)
            assert item.locator("progress").evaluate("p => p.value") == 1
            expect(item.locator(".cj-state")).to_have_text("done")
            expect(item.locator(".cj-meta")).to_contain_text("case2 · sad · louvain · γ 0.8")
            expect(item.locator(".cj-cancel")).to_have_count(0)
            job = item.get_attribute("data-job")
            assert job
            # The bar followed the job's server-sent events (its ticketed stream), not a poll.
            assert any(f"/api/jobs/{job}/events?ticket=" in u for u in requests), requests
            # The form's options reached the server, and the row the page lists is the server's.
            with server.client() as c:
                row = c.get(f"/api/jobs/{job}").json()
                assert row["settings"] == {"descriptor": "case2", "similarity": "sad", "algorithm": "louvain",
                                           "resolution": 0.8}  # fmt: skip
                assert row["state"] == "done" and row["filename"] == "small-route.tar.gz"
                expected = c.get(f"/api/jobs/{job}/result").json()
            # The result link downloads the result document with the page's login cookie.
            result = item.locator("a.cj-result")
            assert result.get_attribute("href") == f"/api/jobs/{job}/result"
            with page.expect_download() as dl:
                result.click()
            got = json.loads(Path(dl.value.path()).read_text())
            assert got == expected
            assert (got["similarity"], got["algorithm"], got["resolution"]) == ("sad", "louvain", 0.8)
            frames, communities = len(got["communities"]), len(set(got["communities"].values()))
            sim = page.request.get(server.base + (item.locator("a.cj-similarity").get_attribute("href") or ""))
            assert sim.ok and sim.body()[:4] == b"\x89PNG"
            # The community viewer opens in the page's viewer pane through the ticketed proxy, and connects.
            item.locator(".cj-viewer").click()
            expect(page.locator("#status")).to_have_text(
                f"community viewer of job {job}: {frames} frames, {communities} communities"
            )
            src = page.locator("#viewer").get_attribute("src") or ""
            assert src.startswith(f"/api/jobs/{job}/viewer/?ticket=")
            viewer = page.frame_locator("#viewer")
            expect(viewer.get_by_text(f"{frames} frames, {communities} communities").first).to_be_visible(timeout=20_000)
            # Localise two of the route's own label frames from the page: the answer the server gives over REST.
            labels = sorted((small_route.parent / "route" / "labels").glob("*.png"))[:2]
            item.locator(".cj-localise-files").set_input_files([str(x) for x in labels])
            item.locator(".cj-localise-go").click()
            expect(item.locator(".cj-localise-out li")).to_have_count(2)
            with server.client() as c:
                files = [("labels", (x.name, x.read_bytes(), "image/png")) for x in labels]
                answer = c.post(f"/api/jobs/{job}/localise", files=files).json()["frames"]
            expect(item.locator(".cj-localise-out li")).to_have_text(
                [f"{f['frame']}: community {f['community']} (confidence {f['confidence']:.2f})" for f in answer]
            )
            not_png = tmp_path / "x.png"
            not_png.write_text("not an image")
            item.locator(".cj-localise-files").set_input_files(str(not_png))
            item.locator(".cj-localise-go").click()
            expect(item.locator(".cj-error-text")).to_have_text("labels: x.png: cannot decode as an image")
            if out := os.environ.get("SEMMAP_JOBS_SCREENSHOT"):
                page.wait_for_timeout(1500)
                page.screenshot(path=out, full_page=True)
            # A reload lists the job from the server (GET /api/jobs), created time included.
            page.reload()
            again = page.locator(f'#cj-list li[data-job="{job}"]')
            expect(again).to_have_attribute("data-state", "done")
            expect(again.locator(".cj-meta")).to_contain_text(job)
            assert not [c for c in console if "Failed to load resource" not in c], console
        finally:
            browser.close()


def test_jobs_page_shows_server_errors_verbatim(server, malformed_route, tmp_path) -> None:
    from playwright.sync_api import expect, sync_playwright

    with sync_playwright() as pw:
        browser, page = _open_page(pw, server)
        try:
            # Refused at the upload: the 422's detail in the form's error line.
            wrong = tmp_path / "route.txt"
            wrong.write_text("not an archive")
            page.set_input_files("#cj-file", str(wrong))
            page.click("#cj-start")
            expect(page.locator("#cj-error")).to_have_text("file: 'route.txt' is not a .zip/.tar.gz route folder")
            expect(page.locator("#cj-list li")).to_have_count(0)
            # Accepted, then failed in the job: the job's error text, as the server wrote it.
            page.set_input_files("#cj-file", str(malformed_route))
            page.click("#cj-start")
            expect(page.locator("#cj-error")).to_have_text("")
            item = page.locator("#cj-list li").first
            expect(item).to_have_attribute("data-state", "failed", timeout=60_000)
            expect(item.locator(".cj-meta")).to_contain_text("case2 · l2 · leiden · γ sweep")
            job = item.get_attribute("data-job")
            with server.client() as c:
                error = c.get(f"/api/jobs/{job}").json()["error"]
            assert "frames.jsonl:3: t: Field required" in error, error
            expect(item.locator(".cj-error-text")).to_have_text(error)
            expect(item.locator("a.cj-result")).to_have_count(0)
        finally:
            browser.close()


def test_jobs_page_cancels_a_queued_job(start_server, tour_archive, small_route) -> None:
    from playwright.sync_api import expect, sync_playwright

    # Two slowed log replays hold both job threads, so the community job waits in the queue.
    server = start_server(env={"SEMMAP_LOG_BATCH_PAUSE_SECONDS": "3"})
    c = server.client()
    blockers = occupy_job_threads(c, tour_archive)
    try:
        with sync_playwright() as pw:
            browser, page = _open_page(pw, server)
            try:
                page.set_input_files("#cj-file", str(small_route))
                page.click("#cj-start")
                item = page.locator("#cj-list li").first
                expect(item).to_have_attribute("data-state", "queued")
                item.locator(".cj-cancel").click()
                expect(item).to_have_attribute("data-state", "cancelled")
                expect(item.locator(".cj-cancel")).to_have_count(0)
                job = item.get_attribute("data-job")
                assert c.get(f"/api/jobs/{job}").json()["state"] == "cancelled"
            finally:
                browser.close()
    finally:
        for job in blockers:  # on a loaded machine a blocker may have finished its replay by now
            c.delete(f"/api/jobs/{job}")
            assert wait_for_job(c, job, timeout_s=120)["state"] in ("cancelled", "done")
        c.close()
