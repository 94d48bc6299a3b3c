"""Real-browser test helpers: Debian's chromium driven by Playwright, started as the machine's probe starts it (no
background networking: the machine's network is closed), and a tour page already logged in."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from service_helpers import TOKEN

CHROMIUM = Path("/usr/bin/chromium")
ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip
needs_chromium = pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (scripts/test.sh installs it)")


@contextmanager
def tour_page(server: Any) -> Iterator[Any]:
    """A Playwright page on ``server``'s tour page, logged in with the test token and shown. A click waits for the
    page to be stable; the embedded viewer's software-WebGL frames share its main thread and can hold it for tens of
    seconds on a loaded machine, so every wait is 120 s (the 30 s default then fails)."""
    from playwright.sync_api import expect, sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.set_default_timeout(120_000)
            page.goto(f"{server.base}/#token={TOKEN}")
            expect(page.locator("#app")).to_be_visible()
            yield page
        finally:
            browser.close()
