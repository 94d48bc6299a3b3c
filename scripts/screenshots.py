"""Screenshots of the tour page and the viewer for the README, taken with Playwright and Debian's chromium from a
running ``semmap demo``.

    .venv/bin/python scripts/screenshots.py [--out docs/images] [--port 8765]

Starts ``semmap demo --speed 0`` on 127.0.0.1:PORT with a throwaway data folder, waits until the demo session is
mapped, narrates "this is the kitchen" (and something it does not understand) from the page, and writes
``viewer.png`` (the embedded viewer) and ``tour-page.png`` (the page, one region's provenance card pinned).
"""

from __future__ import annotations

import argparse
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "images")
    ap.add_argument("--port", type=int, default=8765)
    ap.add_argument("--rooms", type=int, default=3)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="semmap-shots-") as tmp:
        proc = subprocess.Popen(
            [sys.executable, "-m", "mapping.cli", "demo", "--port", str(args.port), "--data", f"{tmp}/demo",
             "--rooms", str(args.rooms), "--speed", "0"],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )  # fmt: skip
        lines: list[str] = []
        threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, "")), daemon=True).start()  # type: ignore[union-attr]
        try:
            shoot(args.out, lines)
        finally:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=60)
        sys.stdout.write("".join(lines))


def _wait(lines: list[str], pattern: str, timeout_s: float) -> re.Match[str]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for line in list(lines):
            if m := re.search(pattern, line):
                return m
        time.sleep(0.2)
    raise TimeoutError(f"no {pattern!r} in the demo's output:\n" + "".join(lines))


def shoot(out: Path, lines: list[str]) -> None:
    from playwright.sync_api import expect, sync_playwright

    url = _wait(lines, r"Open the tour page:\s+(\S+)", 180).group(1)
    _wait(lines, r"semmap demo: mapped", 900)
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1440, "height": 1250})
            page.set_default_timeout(120_000)
            expect.set_options(timeout=120_000)
            page.goto(url)
            expect(page.locator("#regions li").first).to_be_visible()
            page.fill("#chat-input", "this is the kitchen")
            page.click("#chat-send")
            expect(page.locator("#chat-log li").last.locator(".reply")).to_contain_text("→")
            page.fill("#chat-input", "hello there")
            page.click("#chat-send")
            expect(page.locator("#chat-log li").last.locator(".reply")).to_contain_text("Try")
            viewer = page.frame_locator("#viewer")
            expect(viewer.get_by_text("semmap session").first).to_be_visible()
            # viser's notice about software WebGL (headless chromium has no GPU) is closed for the picture.
            notice = viewer.locator(".mantine-Notification-closeButton, button[aria-label='Close']")
            page.wait_for_timeout(3000)
            for i in range(notice.count()):
                notice.nth(i).click()
            page.wait_for_timeout(8000)  # let the viewer draw the scene
            page.locator("#viewer").screenshot(path=str(out / "viewer.png"))
            # The page with the alternative maps listed and the first region's provenance card pinned.
            expect(page.locator("#hypotheses li[data-probability]").first).to_be_visible()
            page.locator("#regions li").first.click()
            expect(page.locator("#provenance-body .factors").first).to_be_visible()
            page.wait_for_timeout(1000)
            page.screenshot(path=str(out / "tour-page.png"))
        finally:
            browser.close()


if __name__ == "__main__":
    main()
