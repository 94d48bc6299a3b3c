"""The URL the demo prints (``/?session=ID#token=…``) opens session ID in a real browser, not the first one."""

from __future__ import annotations

import re

import pytest
from service_helpers import TOKEN
from test_tour_page_browser import ARGS, CHROMIUM


@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (scripts/test.sh installs it)")
def test_printed_url_opens_its_own_session(server) -> None:
    from playwright.sync_api import expect, sync_playwright

    c = server.client()
    first = c.post("/api/sessions", json={"particles": 1, "name": "first"}).json()["id"]
    second = c.post("/api/sessions", json={"particles": 1, "name": "second"}).json()["id"]
    assert first != second
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            # As server/cli.py prints it for the demo's session.
            page.goto(f"{server.base}/?session={second}#token={TOKEN}")
            expect(page.locator("#app")).to_be_visible()
            expect(page).not_to_have_url(re.compile("token"))
            expect(page.locator("#session-select")).to_have_value(second)
            expect(page.locator("#viewer")).to_have_attribute("src", re.compile(rf"^/viewer/{second}/"))
            expect(page).to_have_url(re.compile(rf"\?session={second}$"))  # a reload opens it again
        finally:
            browser.close()
