"""The tour page's profile selector in a real browser: it offers the library's profiles and a session created with
``robust`` maps with it (``POST /api/sessions {"profile": ...}``, docs/web.md)."""

from __future__ import annotations

from browser_helpers import needs_chromium, tour_page

from mapping.config_profiles import profile_names


@needs_chromium
def test_the_tour_page_creates_a_session_with_the_chosen_profile(server) -> None:
    from playwright.sync_api import expect

    with tour_page(server) as page:
        # The page offers exactly the library's profiles, the defaults first.
        assert page.locator("#profile option").evaluate_all("os => os.map(o => o.value)") == profile_names()
        page.select_option("#profile", "robust")
        page.click("#create-session")
        expect(page.locator("#session-info")).to_contain_text("empty: 0 events, 0 nodes, 0 regions, profile robust")
    assert [s["profile"] for s in server.client().get("/api/sessions").json()] == ["robust"]
