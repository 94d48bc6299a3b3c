"""The tour page's chat box answers typed questions from all particles (issue 20), in a real browser: "where is the
kitchen?" gets a place and a probability, and the question is not stored as an utterance."""

from __future__ import annotations

import re

from browser_helpers import needs_chromium, tour_page


@needs_chromium
def test_chat_answers_where_and_which_region(server) -> None:
    from playwright.sync_api import expect

    c = server.client()
    with tour_page(server) as page:
        expect(page).not_to_have_url(re.compile("token"))
        page.fill("#particles", "3")
        page.click("#create-session")
        expect(page.locator("#session-info")).to_contain_text("empty: 0 events")
        page.click("#run-tour")
        expect(page.locator("#session-info")).to_contain_text("finished", timeout=120_000)
        sid = next(s["id"] for s in c.get("/api/sessions").json())
        page.fill("#chat-input", "this is the kitchen")
        page.click("#chat-send")
        expect(page.locator("#chat-log li").last.locator(".reply")).to_have_class("reply understood")
        stored = c.get(f"/api/sessions/{sid}").json()["events"]
        page.fill("#chat-input", "where is the kitchen?")
        page.click("#chat-send")
        answer = page.locator("#chat-log li").last.locator(".reply")
        expect(answer).to_contain_text('"kitchen" is most likely', timeout=60_000)
        expect(answer).to_contain_text(re.compile(r"p = \d\.\d\d, over all 3 particles"))
        expect(answer).to_have_class("reply answer")
        page.fill("#chat-input", "which region am I in?")
        page.click("#chat-send")
        expect(page.locator("#chat-log li").last.locator(".reply")).to_contain_text(
            re.compile(r"^You are in .*\(p = \d\.\d\d\)"), timeout=60_000)
        # Questions are reads: the session stored nothing for them.
        assert c.get(f"/api/sessions/{sid}").json()["events"] == stored
