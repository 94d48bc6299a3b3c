"""The tour page keeps what a user did (issue 21): the chat is re-listed from the server after a reload and a
session switch, with take-back on an older utterance; the session list follows a replay live; every download
parses. Playwright driving Debian's chromium against a real ``semmap serve``."""

from __future__ import annotations

import io
import json
import re
import tarfile

import numpy as np
import pytest
import yaml
from PIL import Image
from service_helpers import TOKEN
from test_tour_page_browser import ARGS, CHROMIUM

WAIT_MS = 120_000  # generous: a replay on a loaded two-core machine


def _check_download(fmt: str, data: bytes, tmp_path) -> None:
    """Each format parses as its consumers read it."""
    if fmt == "semantic-map":
        assert json.loads(data)["schema"] == "semmap.semantic-map/1"
    elif fmt == "geojson":
        gj = json.loads(data)
        assert gj["type"] == "FeatureCollection" and {f["properties"]["kind"] for f in gj["features"]} >= {"node", "region"}
    elif fmt == "tum":
        rows = [line.split() for line in data.decode().splitlines()]
        assert rows and all(len(r) == 8 for r in rows)
    elif fmt == "occupancy":
        with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
            meta = yaml.safe_load(tar.extractfile("map/map.yaml").read())
            image = np.array(Image.open(io.BytesIO(tar.extractfile("map/" + meta["image"]).read())))
        assert meta["resolution"] > 0 and len(meta["origin"]) == 3 and (image == 0).any()
    else:
        import spark_dsg as dsg

        path = tmp_path / "map.dsg.json"
        path.write_bytes(data)
        assert dsg.DynamicSceneGraph.load(str(path)).get_layer(dsg.DsgLayers.ROOMS).num_nodes() >= 1


@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (scripts/test.sh installs it)")
def test_chat_history_take_back_live_list_and_downloads(server, tmp_path) -> None:
    from playwright.sync_api import expect, sync_playwright

    c = server.client()
    other = c.post("/api/sessions", json={"particles": 1, "name": "other"}).json()["id"]
    sid = c.post("/api/sessions", json={"particles": 2, "name": "toured"}).json()["id"]
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900}, accept_downloads=True)
            page.set_default_timeout(WAIT_MS)
            console: list[str] = []
            page.on("console", lambda m: console.append(m.text) if m.type == "error" else None)
            page.goto(f"{server.base}/?session={sid}#token={TOKEN}")
            expect(page.locator("#session-select")).to_have_value(sid)
            option = page.locator(f"#session-select option[value='{sid}']")
            expect(option).to_contain_text("toured · empty")
            expect(page.locator("#label-vs-category")).to_contain_text("label")
            expect(page.locator("#label-vs-category")).to_contain_text("category")
            # A replay started elsewhere (REST): the drop-down follows it without a reload.
            c.post(f"/api/sessions/{sid}/simulate", json={"rooms": 1, "seed": 1, "speed": 0})
            expect(option).to_contain_text(re.compile(r"toured · (mapping|ready|finished) · \d+ nodes"), timeout=WAIT_MS)
            expect(option).to_contain_text("finished", timeout=WAIT_MS)
            logged = [u["text"] for u in c.get(f"/api/sessions/{sid}/utterances").json()]
            assert logged, "the simulated tour narrates"

            page.fill("#chat-input", "this is the kitchen")
            page.click("#chat-send")
            reply = page.locator("#chat-log li").last.locator(".reply")
            expect(reply).to_contain_text("→", timeout=WAIT_MS)

            # A reload re-lists the chat from the server: the tour's own narration and ours.
            page.reload()
            items = page.locator("#chat-log li")
            expect(items).to_have_count(len(logged) + 1)
            expect(items.locator(".said")).to_have_text([*logged, "this is the kitchen"])
            # Take back an older utterance (the first live one the tour said), after the reload.
            older = page.locator("#chat-log li:has(button.withdraw)").first
            index = int(older.get_attribute("data-utterance"))
            assert index < len(logged)
            older.locator("button.withdraw").click()
            struck = page.locator(f"#chat-log li[data-utterance='{index}']")
            expect(struck).to_have_class(re.compile("withdrawn"))
            expect(struck.locator(".reply")).to_contain_text("withdrawn · ")
            assert c.get(f"/api/sessions/{sid}/utterances").json()[index]["withdrawn"]

            # Switching sessions shows that session's (empty) chat, switching back re-lists this one.
            page.select_option("#session-select", other)
            expect(page.locator("#chat-log li")).to_have_count(0)
            page.select_option("#session-select", sid)
            expect(page.locator("#chat-log li")).to_have_count(len(logged) + 1)
            expect(page.locator(f"#chat-log li[data-utterance='{index}']")).to_have_class(re.compile("withdrawn"))
            expect(page.locator(f"#chat-log li[data-utterance='{index}'] button.withdraw")).to_have_count(0)

            # Every download button gives a file that parses.
            links = page.locator("#download-list a")
            expect(links).to_have_count(5)
            for fmt in ("semantic-map", "geojson", "tum", "occupancy", "spark-dsg"):
                with page.expect_download(timeout=WAIT_MS) as info:
                    page.click(f"#download-list a[data-format='{fmt}']")
                path = info.value.path()
                _check_download(fmt, path.read_bytes(), tmp_path)
            assert not [m for m in console if "Failed to load resource" not in m], console
        finally:
            browser.close()
