"""``GET /api/sessions/{id}/utterances`` and the chat's replies in words (issue 21, tour page)."""

from __future__ import annotations

import pytest

from service_helpers import post_tour


def _region(c, sid: str, region: int) -> dict:
    return next(r for r in c.get(f"/api/sessions/{sid}/regions").json() if r["region"] == region)


def test_utterances_list_the_logs_own_and_posted_ones_with_grounding_and_take_back(server, tour_records) -> None:
    c = server.client()
    c.timeout = 300.0
    sid = c.post("/api/sessions", json={"particles": 2, "seed": 0}).json()["id"]
    post_tour(c, sid, tour_records)
    logged = [r["text"] for r in tour_records if r["type"] == "utterance"]
    assert logged, "the simulated tour narrates"

    said = c.post(f"/api/sessions/{sid}/utterances", json={"text": "this is the kitchen"}).json()
    assert said["understood"] and said["utterance"] == len(logged)
    # The reply names the region(s) that moved most, with before -> after, and the after is the map's.
    assert 1 <= len(said["changes"]) <= 2
    top = said["changes"][0]
    assert top["kind"] in ("label", "category") and top["after"] != top["before"]
    now = _region(c, sid, top["region"])
    assert now["labels" if top["kind"] == "label" else "category"][top["name"]] == pytest.approx(top["after"], abs=1e-9)
    assert f"region {top['region']}" in said["message"].lower() and "→" in said["message"]
    assert top["name"].replace("_", " ") in said["message"]

    hello = c.post(f"/api/sessions/{sid}/utterances", json={"text": "hello there"}).json()
    assert not hello["understood"] and hello["reason"] == "no_spatial_content"
    assert "no_spatial_content" not in hello["message"] and "“this is the kitchen”" in hello["message"]

    gone = c.delete(f"/api/sessions/{sid}/utterances/1")  # one of the log's own
    assert gone.status_code == 200, gone.text
    assert gone.json()["message"]

    listed = c.get(f"/api/sessions/{sid}/utterances")
    assert listed.status_code == 200, listed.text
    rows = listed.json()
    assert [r["text"] for r in rows] == [*logged, "this is the kitchen", "hello there"]
    assert [r["utterance"] for r in rows] == list(range(len(rows)))
    assert [r["withdrawn"] for r in rows] == [i == 1 for i in range(len(rows))]
    kitchen, rejected = rows[len(logged)], rows[-1]
    assert kitchen["parse"] == said["parse"] and kitchen["understood"] and kitchen["node"] >= 0
    assert kitchen["grounding"] and kitchen["grounding"][0]["label"] == "kitchen"
    assert kitchen["grounding"][0]["regions"], "an egocentric label lands on the robot's region"
    assert not rejected["understood"] and rejected["grounding"] is None and rejected["message"] == hello["message"]
    # Taking back a listed utterance again is refused, naming the index.
    again = c.delete(f"/api/sessions/{sid}/utterances/1")
    assert again.status_code == 409 and again.json()["detail"].startswith("index: ")
