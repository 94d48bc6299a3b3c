"""Sessions over real HTTP: a full tour posted in batches equals ``semmap map`` on the same input."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from service_helpers import post_tour, without_input
from PIL import Image


def test_rest_tour_equals_semmap_map(server, tour_dir, tour_records, cli_map) -> None:
    c = server.client()
    sid = c.post("/api/sessions", json={"particles": 3, "seed": 0}).json()["id"]
    assert post_tour(c, sid, tour_records) == len(tour_records)
    assert c.post(f"/api/sessions/{sid}/finish").json()["state"] == "finished"
    doc = c.get(f"/api/sessions/{sid}/map").json()
    expected = cli_map(tour_dir)
    assert without_input(doc) == without_input(expected)
    assert doc["provenance"]["input"].startswith("sha256:")
    # Trajectory: the same TUM text as `semmap map --trajectory`.
    tum = c.get(f"/api/sessions/{sid}/trajectory").text
    assert tum == (tour_dir.parent / "tour-map.tum").read_text()
    # The session list reports it with its counts (the finish is a stored record too).
    row = next(s for s in c.get("/api/sessions").json() if s["id"] == sid)
    assert (row["events"], row["nodes"], row["regions"]) == (len(tour_records) + 1, len(doc["nodes"]), len(doc["regions"]))


def test_retried_batches_apply_once_and_gaps_are_409(server, tour_records) -> None:
    c = server.client()
    sid = c.post("/api/sessions", json={"particles": 2}).json()["id"]
    url = f"/api/sessions/{sid}/events"
    first = {"seq": 0, "events": tour_records[:10]}
    assert c.post(url, json=first).json() == {"accepted": 10, "next_seq": 10, "duplicate": False}
    # The same batch again (a retry after a lost answer) is acknowledged, not applied twice.
    assert c.post(url, json=first).json() == {"accepted": 10, "next_seq": 10, "duplicate": True}
    # A batch overlapping the stored tail applies only its new part.
    assert c.post(url, json={"seq": 5, "events": tour_records[5:15]}).json()["next_seq"] == 15
    gap = c.post(url, json={"seq": 20, "events": tour_records[20:25]})
    assert gap.status_code == 409
    assert gap.json() == {"detail": "seq: 20 would leave a gap; expected 15", "next_seq": 15}
    clash = c.post(url, json={"seq": 0, "events": tour_records[1:3]})
    assert clash.status_code == 409 and clash.json()["detail"] == "seq: events 0..1 differ from the ones stored there"
    assert c.get(f"/api/sessions/{sid}").json()["events"] == 15


def test_bad_requests_name_the_field(server, tour_records) -> None:
    c = server.client()
    sid = c.post("/api/sessions", json={"particles": 2}).json()["id"]
    url = f"/api/sessions/{sid}/events"
    bad_scan = {**tour_records[1], "ranges": []}
    cases = [
        ({"seq": 0, "events": [bad_scan]}, "events[0].ranges: is empty"),
        ({"seq": 0, "events": [{"type": "odometry", "t": 0, "x": 0, "y": 0}]}, "events[0].theta: missing"),
        ({"seq": 0, "events": [{"type": "teleport", "t": 0}]}, "events[0].type: unknown event type 'teleport'"),
        ({"seq": -1, "events": []}, "seq: Input should be greater than or equal to 0"),
        ({"events": []}, "seq: missing"),
        ({"seq": 0, "events": [{"type": "image", "t": 0, "file": "../etc/passwd"}]},
         "events[0].file: no uploaded image '../etc/passwd' (POST .../images first)"),
    ]  # fmt: skip
    for body, detail in cases:
        r = c.post(url, json=body)
        assert r.status_code == 422, (body, r.text)
        assert r.json() == {"detail": detail}
    assert c.post("/api/sessions", json={"particles": 0}).json() == {
        "detail": "particles: Input should be greater than or equal to 1"
    }
    assert c.post("/api/sessions", json={"seed": 2**70}).json() == {
        "detail": "seed: Input should be less than or equal to 9223372036854775807"
    }  # SQLite keeps 8-byte integers: this used to be a 500
    lone = c.post("/api/sessions", content=b'{"name": "a\\ud800b"}', headers={"content-type": "application/json"})
    assert lone.status_code == 422 and lone.json()["detail"].startswith("name: Input should be a valid string")
    assert c.post("/api/sessions", content=b"{", headers={"content-type": "application/json"}).status_code == 422
    assert c.get("/api/sessions/nope/map").json() == {"detail": "session_id: no session 'nope'"}
    c.post(url, json={"seq": 0, "events": tour_records[:3]})
    back = c.post(url, json={"seq": 3, "events": [{**tour_records[0], "t": -5.0}]})
    assert back.status_code == 422
    assert back.json()["detail"].startswith("events[0].t: time goes backwards (-5.0 <")
    assert c.get(f"/api/sessions/{sid}/where", params={"label": "spaceship"}).json()["detail"].startswith(
        "label: 'spaceship' is not in the vocabulary"
    )


def test_queries_grid_particles_utterance(server, tour_records) -> None:
    c = server.client()
    sid = c.post("/api/sessions", json={"particles": 3, "seed": 0}).json()["id"]
    post_tour(c, sid, tour_records[:400])
    region = c.get(f"/api/sessions/{sid}/region").json()
    assert abs(sum(region["category"].values()) - 1) < 1e-9 and region["top_label"] in region["labels"]
    where = c.get(f"/api/sessions/{sid}/where", params={"label": "kitchen"}).json()
    ps = [r["p"] for r in where["regions"]]
    assert ps == sorted(ps, reverse=True) and len(where["regions"]) == len(c.get(f"/api/sessions/{sid}/regions").json())
    particles = c.get(f"/api/sessions/{sid}/particles").json()
    assert len(particles["particles"]) == 3
    assert abs(sum(p["weight"] for p in particles["particles"]) - 1) < 1e-9
    png = c.get(f"/api/sessions/{sid}/grid.png")
    assert png.headers["content-type"] == "image/png"
    img = Image.open(io.BytesIO(png.content))
    assert img.mode == "L" and set(np.unique(np.asarray(img)).tolist()) <= {0, 205, 254}
    said = c.post(f"/api/sessions/{sid}/utterances", json={"text": "this is the kitchen"}).json()
    assert said["t"] == tour_records[399]["t"] and said["seq"] == 400
    assert said["parse"]["figure"] == "kitchen" and said["understood"] is True
    assert said["region"]["region"] == region["region"]
    nonsense = c.post(f"/api/sessions/{sid}/utterances", json={"text": "purple monkey dishwasher"}).json()
    assert nonsense["understood"] is False and nonsense["reason"]
    early = c.post(f"/api/sessions/{sid}/utterances", json={"text": "this is the kitchen", "t": 0.0})
    assert early.status_code == 422 and early.json()["detail"].startswith("t: 0.0 is before the session's latest event")
    # The utterances are stored events: the export holds them and an import maps the same.
    export = c.get(f"/api/sessions/{sid}/export").text
    lines = [json.loads(x) for x in export.splitlines()]
    assert lines[0]["type"] == "semmap.session" and [x["text"] for x in lines if x.get("type") == "utterance"][-2:] == [
        "this is the kitchen", "purple monkey dishwasher",
    ]  # fmt: skip
    imported = c.post("/api/sessions/import", files={"file": ("s.jsonl", export.encode())})
    assert imported.status_code == 201, imported.text
    other = imported.json()["id"]
    assert c.get(f"/api/sessions/{other}/map").json() == c.get(f"/api/sessions/{sid}/map").json()
    # A header the session model refuses names the file, its line and the field.
    bad_header = json.dumps({**lines[0], "seed": 2**64}) + "\n" + "\n".join(export.splitlines()[1:])
    refused = c.post("/api/sessions/import", files={"file": ("s.jsonl", bad_header.encode())})
    assert refused.status_code == 422
    assert refused.json() == {"detail": "file: s.jsonl:1: seed: Input should be less than or equal to 9223372036854775807"}


def test_images_are_blobs_by_content_hash(server) -> None:
    c = server.client()
    sid = c.post("/api/sessions", json={}).json()["id"]
    buf = io.BytesIO()
    Image.new("RGB", (4, 3), (10, 20, 30)).save(buf, format="PNG")
    r = c.post(f"/api/sessions/{sid}/images", files={"file": ("cam.png", buf.getvalue())})
    assert r.status_code == 201
    name = r.json()["file"]
    import hashlib

    assert name == hashlib.sha256(buf.getvalue()).hexdigest() + ".png"
    assert (server.data / "blobs" / name).read_bytes() == buf.getvalue()
    ok = c.post(f"/api/sessions/{sid}/events", json={"seq": 0, "events": [{"t": 0, "type": "image", "file": name}]})
    assert ok.status_code == 200
    bad = c.post(f"/api/sessions/{sid}/images", files={"file": ("x.png", b"GIF89a....")})
    assert bad.status_code == 422 and bad.json() == {"detail": "file: 'x.png' is neither a PNG nor a JPEG"}


def test_delete_utterance_takes_it_back_and_survives_a_restart(start_server, tmp_path, tour_records) -> None:
    """DELETE /api/sessions/{id}/utterances/{index}: stored as a withdraw event, so the region's labels return to
    their values before the utterance, and a restarted server (the records replayed) holds the same map."""
    data = tmp_path / "data"
    first = start_server(data)
    c = first.client()
    sid = c.post("/api/sessions", json={"particles": 3, "seed": 0}).json()["id"]
    post_tour(c, sid, tour_records[:400])
    before = c.get(f"/api/sessions/{sid}/region").json()
    said = c.post(f"/api/sessions/{sid}/utterances", json={"text": "this is the kitchen"}).json()
    k = sum(r["type"] == "utterance" for r in tour_records[:400])  # the tour's own utterances come first
    assert said["utterance"] == k and said["regions_changed"] == [before["region"]]
    assert c.get(f"/api/sessions/{sid}/region").json()["labels"]["kitchen"] > before["labels"]["kitchen"]
    gone = c.delete(f"/api/sessions/{sid}/utterances/{k}")
    assert gone.status_code == 200, gone.text
    assert gone.json()["utterance"] == k and gone.json()["seq"] == 401 and gone.json()["regions_changed"] == [before["region"]]
    after = c.get(f"/api/sessions/{sid}/region").json()
    assert after["labels"] == pytest.approx(before["labels"], abs=1e-12)
    again = c.delete(f"/api/sessions/{sid}/utterances/{k}")
    assert again.status_code == 409 and again.json() == {"detail": f"index: utterance {k} is already withdrawn"}
    missing = c.delete(f"/api/sessions/{sid}/utterances/{k + 1}")
    assert missing.status_code == 404
    assert missing.json() == {"detail": f"index: no utterance {k + 1} in this session ({k + 1}, counted from 0)"}
    batch = c.post(f"/api/sessions/{sid}/events", json={"seq": 402, "events": [
        {"t": tour_records[399]["t"], "type": "withdraw", "utterance": k}]})
    assert batch.status_code == 422
    assert batch.json()["detail"].startswith(f"events[0].utterance: utterance {k} is already withdrawn (record:")
    the_map = c.get(f"/api/sessions/{sid}/map").json()
    first.kill9()
    c = start_server(data).client()
    assert c.get(f"/api/sessions/{sid}/map").json() == the_map
    assert c.delete(f"/api/sessions/{sid}/utterances/{k}").status_code == 409
