"""The tour page shows a log job's ``stage`` (estimating the odometry delay, then mapping; sent by the job's event
stream ``GET /api/jobs/{id}/events``) beside the replay's progress, in a real browser (docs/web.md, "Tour")."""

from __future__ import annotations

import json

from browser_helpers import needs_chromium, tour_page

#: The tour's first records: a short log keeps the robust profile's delay estimate and mapping to seconds.
RECORDS = 100


@needs_chromium
def test_the_tour_page_shows_a_robust_log_jobs_stage(server, tour_records, tmp_path) -> None:
    from playwright.sync_api import expect

    log = tmp_path / "short.jsonl"
    log.write_text("".join(json.dumps(r) + "\n" for r in tour_records[:RECORDS]))
    with tour_page(server) as page:
        page.select_option("#profile", "robust")
        page.click("#create-session")
        expect(page.locator("#session-info")).to_contain_text("profile robust")
        page.set_input_files("#log-file", str(log))
        expect(page.locator("#job-status")).to_have_text("replay done", timeout=300_000)
        [job] = server.client().get("/api/jobs", params={"kind": "log"}).json()
        assert (job["state"], job["stage"]) == ("done", "mapping")
        # The page's stage is the server's field, from the job's event stream.
        expect(page.locator("#job-stage")).to_have_text(job["stage"])
