"""The guided-tour page in a real browser (Playwright driving Debian's chromium): create session → run tour →
type "this is the kitchen" → see how it was understood."""

from __future__ import annotations

import os
import re
import shutil

import pytest
from browser_helpers import ARGS, CHROMIUM
from service_helpers import TOKEN



@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (scripts/test.sh installs it)")
def test_tour_page_create_run_narrate(server, tmp_path) -> None:
    from playwright.sync_api import expect, sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            # A click waits for the page to be stable; the embedded viewer's software-WebGL frames share its main
            # thread and can hold it for tens of seconds on a loaded machine (the 30 s default then fails).
            page.set_default_timeout(120_000)
            console: list[str] = []
            page.on("console", lambda m: console.append(m.text) if m.type == "error" else None)
            # The token rides in the fragment (never sent to the server); the page logs in and drops it.
            page.goto(f"{server.base}/#token={TOKEN}")
            expect(page.locator("#app")).to_be_visible()
            # The page drops the token from the address bar once its login has answered (retried, not raced).
            expect(page).not_to_have_url(re.compile("token"))
            page.fill("#particles", "3")
            page.click("#create-session")
            expect(page.locator("#session-info")).to_contain_text("empty: 0 events")
            page.click("#run-tour")
            expect(page.locator("#job-status")).to_have_text("replay done", timeout=120_000)
            expect(page.locator("#session-info")).to_contain_text("finished", timeout=120_000)
            expect(page.locator("#regions li").first).to_be_visible(timeout=120_000)
            expect(page.locator("#current-region")).to_contain_text("You are in region")
            page.fill("#chat-input", "this is the kitchen")
            page.click("#chat-send")
            reply = page.locator("#chat-log li").last.locator(".reply")
            expect(reply).to_contain_text("figure “kitchen”", timeout=120_000)
            expect(reply).to_have_class("reply understood")
            # The narration is grounded: the reply says in words which region's label moved, before → after.
            expect(reply).to_contain_text(re.compile(r"[Rr]egion \d+: (label|category) “[^”]+” [\d.]+% → [\d.]+%"))
            # ... and can be taken back: DELETE .../utterances/{index}, the labels it moved move back.
            said = page.locator("#chat-log li").last
            said.locator("button.withdraw").click()
            expect(said.locator(".reply")).to_contain_text("withdrawn · ", timeout=120_000)
            expect(said).to_have_class(re.compile("withdrawn"))
            expect(said.locator("button.withdraw")).to_have_count(0)
            page.fill("#chat-input", "purple monkey dishwasher")
            page.press("#chat-input", "Enter")
            rejected = page.locator("#chat-log li").last.locator(".reply")
            # A rejection is a sentence with an example of what is understood, not the parser's code.
            expect(rejected).to_contain_text("Try “this is the kitchen”", timeout=120_000)
            expect(rejected).not_to_contain_text("no_spatial_content")
            # The viewer is embedded through the ticketed proxy.
            src = page.locator("#viewer").get_attribute("src") or ""
            assert src.startswith("/viewer/") and "ticket=" in src
            # ... and the viser client inside it connected: it shows the session's label and our GUI.
            viewer = page.frame_locator("#viewer")
            expect(viewer.get_by_text("semmap session").first).to_be_visible(timeout=120_000)
            expect(viewer.get_by_text("ghost all trajectories").first).to_be_visible(timeout=120_000)
            page.wait_for_timeout(1500)
            shot = tmp_path / "tour_page.png"
            page.screenshot(path=str(shot), full_page=True, timeout=180_000)
            assert shot.stat().st_size > 10_000
            if out := os.environ.get("SEMMAP_SCREENSHOT"):
                shutil.copy(shot, out)
            assert not [c for c in console if "Failed to load resource" not in c], console
        finally:
            browser.close()


@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (scripts/test.sh installs it)")
def test_tour_page_uploads_a_log_with_progress(server, tour_archive) -> None:
    from playwright.sync_api import expect, sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, headless=True)
        try:
            page = browser.new_page()
            page.goto(f"{server.base}/")
            # No token in the URL: the page asks for it.
            expect(page.locator("#login")).to_be_visible()
            page.fill("#token", "wrong")
            page.click("#login-form button")
            expect(page.locator("#login-error")).to_have_text("token: wrong token")
            page.fill("#token", TOKEN)
            page.click("#login-form button")
            expect(page.locator("#app")).to_be_visible()
            page.click("#create-session")
            expect(page.locator("#session-info")).to_contain_text("empty")
            page.set_input_files("#log-file", str(tour_archive))
            expect(page.locator("#job-status")).to_have_text("replay done", timeout=120_000)
            assert page.locator("#progress").evaluate("p => p.value") == 1
            expect(page.locator("#session-info")).to_contain_text("finished", timeout=120_000)
        finally:
            browser.close()
