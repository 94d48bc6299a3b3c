"""The tour page's profile selector in a real browser: it offers the library's profiles and a session created with
``robust`` maps with it (``POST /api/sessions {"profile": ...}``, docs/web.md)."""

from __future__ import annotations

from pathlib import Path

import pytest
from service_helpers import TOKEN

from mapping.config_profiles import profile_names


CHROMIUM = Path("/usr/bin/chromium")


@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (scripts/test.sh installs it)")
def test_the_tour_page_creates_a_session_with_the_chosen_profile(server) -> None:
    from playwright.sync_api import expect, sync_playwright

    from test_tour_page_browser import ARGS

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.set_default_timeout(120_000)
            page.goto(f"{server.base}/#token={TOKEN}")
            expect(page.locator("#app")).to_be_visible()
            # The page offers exactly the library's profiles, the defaults first.
            assert page.locator("#profile option").evaluate_all("os => os.map(o => o.value)") == profile_names()
            page.select_option("#profile", "robust")
            page.click("#create-session")
            expect(page.locator("#session-info")).to_contain_text("empty: 0 events, 0 nodes, 0 regions, profile robust")
        finally:
            browser.close()
    assert [s["profile"] for s in server.client().get("/api/sessions").json()] == ["robust"]
