"""The tour page shows the map's uncertainty (issue 20 items 1, 3, 4; issue 21 "pies present with legend"), in
Chromium against a real server: a region's provenance on click and on hover, in words and as the REST route says;
the alternative maps with probabilities that sum to at most 1, and flipping to one shows its regions; the correction
controls (or a sentence saying the server has none); the embedded viewer's category pies and their legend."""

from __future__ import annotations

import json
import os
import re
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from service_helpers import TOKEN, ServerProcess
from test_community_viewer_scene import GL_ARGS
from test_tour_page_browser import ARGS, CHROMIUM

pytestmark = pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (scripts/test.sh installs it)")

CORRECTIONS = "/api/sessions/{session_id}/corrections"
ACTION_MS = 120_000  # a click waits for the page to be stable; the viewer's WebGL frames are slow on a busy machine


def _mapped(client: Any, *, particles: int = 5) -> str:
    """A finished simulated one-room tour (seed 0): 13 nodes, 2 regions, 2 distinct topologies among 5 particles."""
    sid = client.post("/api/sessions", json={"particles": particles, "seed": 0}).json()["id"]
    r = client.post(f"/api/sessions/{sid}/simulate", json={"rooms": 1, "seed": 0, "speed": 0})
    assert r.status_code == 202, r.text
    for _ in range(1200):  # bounded: 10 min
        if client.get(f"/api/sessions/{sid}").json()["state"] == "finished":
            return sid
        time.sleep(0.5)
    raise AssertionError(f"session {sid} did not finish its replay")


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[ServerProcess, str]]:
    """One real server and one finished session for the read-only tests of this module."""
    s = ServerProcess(tmp_path_factory.mktemp("uncertainty") / "data")
    try:
        yield s, _mapped(s.client())
    finally:
        s.stop()


def _has_corrections(s: ServerProcess) -> bool:
    return CORRECTIONS in s.client().get("/openapi.json").json()["paths"]


def _open(pw: Any, s: ServerProcess, sid: str, *, args: list[str] = ARGS) -> tuple[Any, Any]:
    from playwright.sync_api import expect

    browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=args, headless=True)
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    page.set_default_timeout(ACTION_MS)
    page.goto(f"{s.base}/?session={sid}#token={TOKEN}")
    expect(page.locator("#regions li").first).to_be_visible(timeout=120_000)
    return browser, page


def _signed(d: float) -> str:
    return f"{'+' if d >= 0 else '−'}{abs(100 * d):.1f} pts"


def test_provenance_on_click_and_hover(served: tuple[ServerProcess, str]) -> None:
    from playwright.sync_api import expect, sync_playwright

    s, sid = served
    c = s.client()
    regions = c.get(f"/api/sessions/{sid}/regions").json()
    docs = {r["region"]: c.get(f"/api/sessions/{sid}/regions/{r['region']}/provenance").json() for r in regions}
    said = {r: [f for f in d["factors"] if f["kind"] == "utterance"] for r, d in docs.items()}
    region = next(r for r in docs if said[r])  # the tour's narration grounded an utterance here
    other = next(r for r in docs if r != region)
    doc = docs[region]
    with sync_playwright() as pw:
        browser, page = _open(pw, s, sid)
        try:
            card = page.locator("#provenance")
            expect(card).to_be_hidden()
            page.locator(f'#regions li[data-region="{region}"]').click()
            expect(card).to_be_visible()
            expect(card).to_have_class(re.compile("pinned"))
            expect(page.locator("#provenance-title")).to_have_text(f"Why R{region} is what it is")
            narration = card.locator('ul.factors[data-kind="Narration"] > li')
            expect(narration).to_have_count(len(said[region]))
            for item, f in zip(narration.all(), said[region]):
                # Each utterance in words: what was said, its index, where and how surely it was grounded.
                expect(item).to_contain_text(f"You said “{f['text']}” (utterance {f['utterance']}, {f['parse']})")
                nodes = ", ".join(str(g["node"]) for g in f["grounding"])
                expect(item).to_contain_text(f"at node{'s' if len(f['grounding']) > 1 else ''} {nodes} "
                                             f"with probability {f['grounding_probability']:.2f}")  # fmt: skip
                # ... and its effect: the category it moved most, in percentage points, as the route computed it.
                name, d = max(f["effect"]["category"].items(), key=lambda kv: abs(kv[1]))
                expect(item.locator(".effect")).to_contain_text(f"category {name.replace('_', ' ')} {_signed(d)}")
            outputs = [f for f in doc["factors"] if f["kind"] == "appearance"]
            expect(card.locator('ul.factors[data-kind="Classifier outputs"] > li')).to_have_count(len(outputs))
            expect(card.locator("h4", has_text="Classifier outputs")).to_have_text(f"Classifier outputs ({len(outputs)})")
            first = max(outputs, key=lambda f: abs(f["effect"]["top_category_log_odds"]) + abs(f["effect"]["top_label_log_odds"]))
            expect(card.locator('ul.factors[data-kind="Classifier outputs"] > li').first).to_contain_text(
                f"{first['source'].capitalize()} classifier output at node {first['node']}")
            expect(card).to_contain_text(f"{len(doc['nodes'])} nodes")
            text = card.inner_text()
            assert "{" not in text and "log_odds" not in text and "_" not in text, text  # words, not JSON
            # Hovering another region shows its card; leaving it brings the pinned one back.
            page.locator(f'#regions li[data-region="{other}"]').hover()
            expect(page.locator("#provenance-title")).to_have_text(f"Why R{other} is what it is")
            expect(card).not_to_have_class(re.compile("pinned"))
            page.locator("#session-info").hover()
            expect(page.locator("#provenance-title")).to_have_text(f"Why R{region} is what it is")
            expect(card.locator('ul.factors[data-kind="Narration"] > li')).to_have_count(len(said[region]))
            page.locator("#provenance-close").click()
            expect(card).to_be_hidden()
            # Unpinned, a hover shows the card and leaving hides it.
            page.locator(f'#regions li[data-region="{other}"]').hover()
            expect(page.locator("#provenance-title")).to_have_text(f"Why R{other} is what it is")
            page.locator("#session-info").hover()
            expect(card).to_be_hidden()
        finally:
            browser.close()


def test_alternative_maps_probabilities_and_flip(served: tuple[ServerProcess, str]) -> None:
    from playwright.sync_api import expect, sync_playwright

    s, sid = served
    c = s.client()
    answer = c.get(f"/api/sessions/{sid}/hypotheses?k=5").json()
    hyps = answer["hypotheses"]
    assert len(hyps) >= 2, "seed 0 with 5 particles keeps two topologies (the panel needs an alternative to flip to)"
    live = c.get(f"/api/sessions/{sid}/regions").json()
    with sync_playwright() as pw:
        browser, page = _open(pw, s, sid)
        try:
            items = page.locator("#hypotheses li")
            expect(items).to_have_count(1 + len(hyps))  # "live map", then one per distinct map
            expect(items.first.locator("input")).to_be_checked()
            shown = page.locator("#hypotheses li[data-probability]")
            probs = [float(p) for p in shown.evaluate_all("els => els.map((e) => e.dataset.probability)")]
            assert sum(probs) <= 1 + 1e-9 and all(p > 0 for p in probs)
            assert probs == sorted(probs, reverse=True)
            np.testing.assert_allclose(probs, [h["probability"] for h in hyps], atol=1e-12)
            for item, h in zip(shown.all(), hyps):
                expect(item).to_contain_text(f"p = {h['probability']:.2f}")
            expect(page.locator("#hypotheses-total")).to_contain_text(f"together p = {answer['total_probability']:.2f}")
            # The second map's difference from the first, in words (the tour's: one region spans two of #1's).
            second = hyps[1]
            for j in second["diff"]["joined"]:
                expect(shown.nth(1).locator(".diff")).to_contain_text(
                    f"R{j['region']} joins " + ", ".join(f"R{r}" for r in j["top_regions"]) + " of #1")
            # Flipping to it: its regions in the regions panel, its trajectory under the viewer.
            shown.nth(1).locator("input").check()
            expect(page.locator("#regions-source")).to_contain_text(f"map #2 (p = {second['probability']:.2f})")
            expect(page.locator("#regions-source")).to_contain_text(f"particle {second['representative']}")
            expect(page.locator("#regions li")).to_have_count(len(second["map"]["regions"]))
            for r in second["map"]["regions"]:
                expect(page.locator(f'#regions li[data-region="{r["id"]}"]')).to_contain_text(f"{len(r['nodes'])} nodes")
            expect(page.locator("#hyp-map")).to_be_visible()
            expect(page.locator("#hyp-map circle")).to_have_count(len(second["map"]["nodes"]))
            if not second["holds_ml"]:  # provenance is the ML particle's: the card says so instead of guessing
                page.locator("#regions li").first.hover()
                expect(page.locator("#provenance-body")).to_contain_text("most likely particle's regions only")
            # ... and back to the live map.
            items.first.locator("input").check()
            expect(page.locator("#regions li")).to_have_count(len(live))
            expect(page.locator("#hyp-map")).to_be_hidden()
            expect(page.locator("#regions-source")).to_have_text("")
            if out := os.environ.get("SEMMAP_SCREENSHOT"):
                page.screenshot(path=str(Path(out).with_name(Path(out).stem + "-hypotheses.png")))
        finally:
            browser.close()


def test_corrections_from_the_page(served: tuple[ServerProcess, str]) -> None:
    """Rename, merge with, split at, not the same place, each undone, from the pinned region's card: the page sends
    the bodies of issue 20 item 5 and the server lists and undoes them."""
    from playwright.sync_api import expect, sync_playwright

    s, _ = served
    assert _has_corrections(s), f"the server's OpenAPI schema lists no {CORRECTIONS} route"
    c = s.client()
    sid = _mapped(c)  # its own session: corrections change the map
    regions = c.get(f"/api/sessions/{sid}/regions").json()
    big = max(regions, key=lambda r: r["nodes"])
    region, other = big["region"], next(r["region"] for r in regions if r["region"] != big["region"])
    nodes = c.get(f"/api/sessions/{sid}/regions/{region}/provenance").json()["nodes"]
    at = nodes[len(nodes) // 2]
    before = {r["region"]: r["top_label"] for r in regions}
    before_p = {r["region"]: r["labels"] for r in regions}
    with sync_playwright() as pw:
        browser, page = _open(pw, s, sid)
        sent: list[dict[str, Any]] = []
        page.on("request", lambda q: sent.append(json.loads(q.post_data or "{}"))
                if q.method == "POST" and q.url.endswith("/corrections") else None)  # fmt: skip
        try:
            expect(page.locator("#corrections-note")).to_contain_text("No corrections yet")
            page.locator(f'#regions li[data-region="{region}"]').click()
            box = page.locator("#corrections-box")
            expect(box.locator(".correction.rename button")).to_be_visible()

            def stored_then_undone(want: dict[str, Any]) -> None:
                expect(page.locator("#correction-status")).to_contain_text("stored as correction", timeout=120_000)
                assert sent[-1] == want, sent
                index = int(re.search(r"stored as correction (\d+)", page.locator("#correction-status").inner_text())[1])
                item = page.locator(f'#corrections-list li[data-index="{index}"]')
                expect(item).to_be_visible()
                item.locator("button.undo").click()
                expect(page.locator("#correction-status")).to_have_text(f"correction {index} undone", timeout=120_000)
                expect(item).to_have_class(re.compile("undone"))
                if not page.locator("#provenance").evaluate("e => !e.hidden && e.classList.contains('pinned')"):
                    page.locator(f'#regions li[data-region="{region}"]').click()  # pinned again (a click toggles)
                expect(box.locator(".correction.rename button")).to_be_visible()

            box.locator("input.rename-label").fill("kitchen")
            box.locator(".correction.rename button").click()
            expect(page.locator("#correction-status")).to_contain_text("stored as correction", timeout=120_000)
            # The rename is evidence, not an edit: P(kitchen) rises in the region (a strong conference-room category
            # may still keep its label on top), and the page's row shows the label the server now ranks first.
            after = {r["region"]: r for r in c.get(f"/api/sessions/{sid}/regions").json()}
            assert after[region]["labels"].get("kitchen", 0.0) > before_p[region].get("kitchen", 0.0)
            expect(page.locator(f'#regions li[data-region="{region}"]')).to_contain_text(
                f"label: {after[region]['top_label']}", timeout=120_000)
            stored_then_undone({"kind": "rename", "region": region, "label": "kitchen"})
            expect(page.locator(f'#regions li[data-region="{region}"]')).to_contain_text(
                f"label: {before[region]}", timeout=120_000)
            assert {r["region"]: r["top_label"] for r in c.get(f"/api/sessions/{sid}/regions").json()} == before
            box.locator(".correction.merge select").select_option(str(other))
            box.locator(".correction.merge button").click()
            stored_then_undone({"kind": "merge", "regions": [region, other]})
            box.locator(".correction.split select").select_option(str(at))
            box.locator(".correction.split button").click()
            stored_then_undone({"kind": "split", "region": region, "at_node": at})
            box.locator(".correction.not-same select").select_option(str(other))
            box.locator(".correction.not-same button").click()
            stored_then_undone({"kind": "not_same", "regions": [region, other]})
            listed = c.get(f"/api/sessions/{sid}/corrections").json()
            assert len(listed if isinstance(listed, list) else listed["corrections"]) == 4
        finally:
            browser.close()


def test_embedded_viewer_shows_category_pies_with_a_legend(served: tuple[ServerProcess, str], tmp_path: Path) -> None:
    """In the tour page's viewer (SwiftShader WebGL): the legend lists every category some region has, each with its
    colour, and the pies are drawn: hiding the "pies" layer takes pixels of the legend's colours off the 3D view."""
    from playwright.sync_api import expect, sync_playwright

    from server.scene import category_colour, readable

    s, sid = served
    regions = s.client().get(f"/api/sessions/{sid}/regions").json()
    names = list(regions[0]["category"])  # the particle's categories, in order: colour = category_colour(index)
    legend = [(readable(n), category_colour(j)) for j, n in enumerate(names) if any(r["category"][n] > 0 for r in regions)]
    with sync_playwright() as pw:
        browser, page = _open(pw, s, sid, args=GL_ARGS)
        try:
            viewer = page.frame_locator("#viewer")
            expect(viewer.get_by_text("Legend", exact=True)).to_be_visible(timeout=120_000)

            def row(label: str) -> Any:
                return viewer.get_by_text(label, exact=True).locator("xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]")

            for name, (r, g, b) in legend:
                expect(row(name).locator("input")).to_have_value(f"rgb({r}, {g}, {b})", timeout=120_000)
            pies = row("pies").locator("input[type=checkbox]")
            expect(pies).to_be_checked()
            for close in viewer.locator(".mantine-Notification-closeButton").all():  # viser's software-WebGL notice
                close.click()
            shot = tmp_path / "viewer.png"

            def picture() -> np.ndarray:
                page.locator("#viewer").screenshot(path=str(shot))
                import cv2

                return cv2.cvtColor(cv2.imread(str(shot), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB).astype(int)

            def settled() -> np.ndarray:
                """The first picture equal to the one before it (the scene's messages and a toggle can still be
                arriving on a loaded machine)."""
                last = None
                for _ in range(120):  # bounded
                    page.wait_for_timeout(500)
                    img = picture()
                    if last is not None and np.array_equal(img, last):
                        return img
                    last = img
                raise AssertionError("the viewer's picture did not settle")

            def legend_hued(img: np.ndarray) -> np.ndarray:
                """Pixels of a legend colour's hue (pies are lit and blended, so their shade is not exact)."""
                import cv2

                hsv = cv2.cvtColor(np.ascontiguousarray(img.astype(np.uint8)), cv2.COLOR_RGB2HSV).astype(int)
                out = np.zeros(img.shape[:2], bool)
                for _, rgb in legend:
                    h = int(cv2.cvtColor(np.uint8([[rgb]]), cv2.COLOR_RGB2HSV)[0, 0, 0])
                    d = np.abs(hsv[..., 0] - h)
                    out |= (np.minimum(d, 180 - d) <= 6) & (hsv[..., 1] >= 60) & (hsv[..., 2] >= 60)
                return out

            with_pies = settled()
            pies.uncheck()
            expect(pies).not_to_be_checked()
            without = settled()
            gone = legend_hued(with_pies) & ~legend_hued(without)
            assert gone.sum() >= 200, f"hiding the pies took only {gone.sum()} legend-coloured pixels off the view"
            pies.check()
            back = settled()
            assert (legend_hued(back) & gone).sum() >= 0.8 * gone.sum()  # the pies come back where they were
            if out := os.environ.get("SEMMAP_SCREENSHOT"):
                shutil.copy(shot, Path(out).with_name(Path(out).stem + "-viewer.png"))
        finally:
            browser.close()
