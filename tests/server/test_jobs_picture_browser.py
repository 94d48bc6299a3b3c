"""A finished community job shown as a picture on the page (issue 21): the route coloured by community, each
community's class histogram and the per-area table, and its GeoJSON download (Chromium, a real server)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from service_helpers import TOKEN, route_archive, wait_for_job
from test_tour_page_browser import ARGS, CHROMIUM

WAIT_MS = 120_000


@pytest.fixture(scope="module")
def route_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A generated drive through three areas (ground truth in truth.jsonl)."""
    from mapping.urban.synthetic_route import simulate_route

    root = tmp_path_factory.mktemp("route") / "route"
    simulate_route(root, rng=np.random.default_rng(0), n_frames=60, n_areas=3, width=160, height=120)
    return root


@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (scripts/test.sh installs it)")
def test_job_result_picture_and_geojson(server, route_dir) -> None:
    from playwright.sync_api import expect, sync_playwright

    truth = [json.loads(x) for x in (route_dir / "truth.jsonl").read_text().splitlines() if x.strip()]
    areas = sorted({t["area"] for t in truth})
    with server.client() as c:
        c.timeout = 300.0
        files = {"file": ("route.tar.gz", route_archive(route_dir), "application/gzip")}
        job = c.post("/api/jobs/communities", files=files, data={"resolution": "1.0"}).json()["job"]
        assert wait_for_job(c, job, timeout_s=300)["state"] == "done"
        result = c.get(f"/api/jobs/{job}/result").json()
        summary = c.get(f"/api/jobs/{job}/files/summary.json").json()
    communities = sorted(set(result["communities"].values()))
    # The summary is the result's: every frame drawn with its community, histograms that are distributions.
    assert summary["route"]["community"] == [result["communities"][n] for n in sorted(result["communities"])] or (
        sorted(summary["route"]["community"]) == sorted(result["communities"].values())
    )
    assert [s["community"] for s in summary["communities"]] == communities
    assert sum(s["frames"] for s in summary["communities"]) == len(result["communities"])
    for s in summary["communities"]:
        assert s["classes"] and sum(s["classes"].values()) == pytest.approx(1.0, abs=1e-3)
    assert [a["area"] for a in summary["areas"]] == areas
    assert [a["accuracy"] for a in summary["areas"]] == [result["evaluation"]["per_area"][str(a)] for a in areas]

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 1000}, accept_downloads=True)
            page.set_default_timeout(WAIT_MS)
            page.goto(f"{server.base}/#token={TOKEN}")
            item = page.locator(f"#cj-list li[data-job='{job}']")
            expect(item).to_have_attribute("data-state", "done")
            picture = item.locator(".cj-picture")
            # The route, one polyline per run of a community, in every community's colour.
            # (A straight drive's polylines have no height: Playwright calls them hidden, so the svg is checked.)
            expect(picture.locator("svg.cj-route-svg")).to_be_visible()
            drawn = {int(x) for x in picture.locator("svg polyline").evaluate_all(
                "ps => ps.map(p => p.getAttribute('data-community'))")}  # fmt: skip
            assert drawn == set(communities)
            # One class histogram per community, its segments the classes it holds.
            expect(picture.locator(".cj-hist-row")).to_have_count(len(communities))
            for s in summary["communities"]:
                segs = picture.locator(f".cj-hist-row[data-community='{s['community']}'] .cj-hist-bar span")
                expect(segs).to_have_count(len(s["classes"]))
            # The per-area table: a row per ground-truth area with its matched community and accuracy.
            rows = picture.locator("table.cj-areas tbody tr")
            expect(rows).to_have_count(len(areas))
            first = summary["areas"][0]
            expect(rows.first).to_contain_text(f"{100 * first['accuracy']:.0f}%")
            # The GeoJSON download: one feature per community, every frame on its community's lines.
            with page.expect_download(timeout=WAIT_MS) as dl:
                item.locator("a.cj-geojson").click()
            gj = json.loads(Path(dl.value.path()).read_text())
            assert gj["type"] == "FeatureCollection"
            assert [f["properties"]["community"] for f in gj["features"]] == communities
            assert sum(f["properties"]["frames"] for f in gj["features"]) == len(result["communities"])
            for f in gj["features"]:
                assert f["geometry"]["type"] == "MultiLineString"
                assert all(len(line) >= 2 and all(len(p) == 2 for p in line) for line in f["geometry"]["coordinates"])
        finally:
            browser.close()
