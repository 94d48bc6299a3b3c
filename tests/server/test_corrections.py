"""``/api/sessions/{id}/corrections`` (issue 20 item 4): rename, merge, split and not_same act on every particle, are
stored like every event (kill -9 + restart replays them to the same map) and an undo gives exactly the map of the
session never corrected. Real server, real SQLite."""

from __future__ import annotations

import httpx
from service_helpers import post_tour, without_input

# The one-room tour halfway (nodes 0..15): the ML particle's regions are 0 = nodes 5..15 and 1 = nodes 0..4.
CORRECTIONS = {
    "rename": {"kind": "rename", "region": 0, "label": "lab"},
    "merge": {"kind": "merge", "regions": [1, 0]},
    "split": {"kind": "split", "region": 0, "at_node": 10},
    "not_same": {"kind": "not_same", "regions": [0, 1]},
}


def _session(c: httpx.Client) -> str:
    return c.post("/api/sessions", json={"particles": 3, "seed": 0}).json()["id"]


def _corrected(c: httpx.Client, records: list[dict], body: dict | None) -> tuple[str, dict | None]:
    """A finished session of ``records`` with ``body`` posted as a correction halfway (none: never corrected)."""
    sid = _session(c)
    half = len(records) // 2
    post_tour(c, sid, records[:half])
    answer = None
    if body is not None:
        r = c.post(f"/api/sessions/{sid}/corrections", json=body)
        assert r.status_code == 200, r.text
        answer = r.json()
    shift = int(body is not None)  # the correction took seq `half`
    for i in range(half, len(records), 40):
        r = c.post(f"/api/sessions/{sid}/events", json={"seq": i + shift, "events": records[i : i + 40]})
        assert r.status_code == 200, r.text
    assert c.post(f"/api/sessions/{sid}/finish").json()["state"] == "finished"
    return sid, answer


def _maps(c: httpx.Client, sid: str) -> list[dict]:
    """Every distinct map (hypothesis) of the session: together they hold every particle."""
    doc = c.get(f"/api/sessions/{sid}/hypotheses", params={"k": 50}).json()
    assert sum(len(h["particles"]) for h in doc["hypotheses"]) == 3
    return [h["map"] for h in doc["hypotheses"]]


def _region(doc: dict, node: int) -> int:
    return doc["nodes"][node]["region"]


def _label(doc: dict, node: int, label: str) -> float:
    region = next(r for r in doc["regions"] if r["id"] == _region(doc, node))
    return region["labels"].get(label, 0.0)


def _holds(kind: str, doc: dict) -> bool:
    if kind == "merge":
        return _region(doc, 2) == _region(doc, 7)
    if kind == "split":
        return _region(doc, 7) != _region(doc, 12)
    if kind == "not_same":
        return _region(doc, 2) != _region(doc, 7)
    return True


def test_each_correction_survives_kill9_and_its_undo_gives_the_uncorrected_map(start_server, tmp_path, tour_records) -> None:
    data = tmp_path / "data"
    first = start_server(data)
    c = first.client()
    c.timeout = 300.0
    base_sid, _ = _corrected(c, tour_records, None)
    base = without_input(c.get(f"/api/sessions/{base_sid}/map").json())
    sessions: dict[str, str] = {}
    maps: dict[str, dict] = {}
    for kind, body in CORRECTIONS.items():
        sid, answer = _corrected(c, tour_records, body)
        assert answer is not None and answer["index"] == 0 and answer["kind"] == kind and answer["message"]
        sessions[kind], maps[kind] = sid, without_input(c.get(f"/api/sessions/{sid}/map").json())
        assert all(_holds(kind, doc) for doc in _maps(c, sid)), kind
    # The anchors are the ML regions' node sets when the correction was made.
    assert c.get(f"/api/sessions/{sessions['split']}/corrections").json()[0]["nodes"] == [list(range(5, 10)),
                                                                                          list(range(10, 16))]
    assert c.get(f"/api/sessions/{sessions['merge']}/corrections").json()[0]["nodes"] == [list(range(5)),
                                                                                          list(range(5, 16))]
    # Each correction changed the map (a merge and a split of the topology; the rename raised the label everywhere).
    for kind in ("merge", "split"):
        assert maps[kind]["regions"] != base["regions"], kind
    for doc in _maps(c, sessions["rename"]):
        assert _label(doc, 7, "lab") > 0.25 > 10 * _label(base, 7, "lab"), doc["regions"]
    # The rename is a factor of the region's provenance, with its effect.
    prov = c.get(f"/api/sessions/{sessions['rename']}/regions/{_region(maps['rename'], 7)}/provenance").json()
    factor = next(f for f in prov["factors"] if f["kind"] == "correction")
    assert factor["correction"] == 0 and factor["text"] == "rename: lab" and factor["effect"]["labels"]["lab"] > 0.2

    first.kill9()
    second = start_server(data)
    c = second.client()
    c.timeout = 300.0
    for kind, sid in sessions.items():
        assert without_input(c.get(f"/api/sessions/{sid}/map").json()) == maps[kind], kind
        rows = c.get(f"/api/sessions/{sid}/corrections").json()
        assert [(r["index"], r["kind"], r["withdrawn"]) for r in rows] == [(0, kind, False)]
        # Undo: exactly the map of the session never corrected.
        gone = c.delete(f"/api/sessions/{sid}/corrections/0")
        assert gone.status_code == 200, gone.text
        assert gone.json()["withdrawn"] and gone.json()["index"] == 0
        assert without_input(c.get(f"/api/sessions/{sid}/map").json()) == base, kind
        again = c.delete(f"/api/sessions/{sid}/corrections/0")
        assert again.status_code == 409 and again.json()["detail"] == "index: correction 0 is already withdrawn"

    second.kill9()
    third = start_server(data)
    c = third.client()
    c.timeout = 300.0
    for kind, sid in sessions.items():  # the undo replays too
        assert without_input(c.get(f"/api/sessions/{sid}/map").json()) == base, kind
        assert c.get(f"/api/sessions/{sid}/corrections").json()[0]["withdrawn"]


def test_corrections_name_the_bad_field(server, tour_records) -> None:
    c = server.client()
    c.timeout = 300.0
    sid = _session(c)
    early = c.post(f"/api/sessions/{sid}/corrections", json=CORRECTIONS["rename"])
    assert early.status_code == 409 and early.json()["detail"].startswith("session_id: ")
    post_tour(c, sid, tour_records[: len(tour_records) // 2])
    url = f"/api/sessions/{sid}/corrections"
    cases = [
        ({"kind": "rename", "region": 9, "label": "lab"}, "region: no region 9 in the map (regions 0, 1)"),
        ({"kind": "rename", "region": 0, "label": "xyzzy"}, "label: 'xyzzy' is not a place word this map knows"),
        ({"kind": "rename", "region": 0}, "label: required for a rename"),
        ({"kind": "merge", "regions": [0, 7]}, "regions[1]: no region 7 in the map (regions 0, 1)"),
        ({"kind": "merge", "regions": [0, 0]}, "regions: names region 0 twice"),
        ({"kind": "not_same", "regions": [0]}, "regions: a not_same names two regions"),
        ({"kind": "split", "region": 0, "at_node": 3}, "at_node: node 3 is not in region 0 (its nodes 5..15)"),
        ({"kind": "split", "region": 0, "at_node": 5},
         "at_node: node 5 is region 0's first node: nothing would be left before it"),
        ({"kind": "split", "region": 0}, "at_node: required for a split"),
        ({"kind": "merge", "regions": [0, 1], "label": "lab"}, "label: not allowed for a merge"),
    ]
    for body, detail in cases:
        r = c.post(url, json=body)
        assert (r.status_code, r.json()["detail"]) == (422, detail), body
    bad_kind = c.post(url, json={"kind": "paint", "region": 0})
    assert bad_kind.status_code == 422 and bad_kind.json()["detail"].startswith("kind: ")
    assert c.get(url).json() == [], "nothing refused was stored"
    missing = c.delete(f"{url}/0")
    assert missing.status_code == 404 and missing.json()["detail"] == "index: no correction 0 in this session (0, counted from 0)"
    # A raw undo in an event batch is checked like a withdraw.
    raw = c.post(f"/api/sessions/{sid}/events", json={"seq": len(tour_records) // 2,
                                                     "events": [{"t": 1e6, "type": "withdraw_correction", "correction": 0}]})
    assert raw.status_code == 422
    assert raw.json()["detail"] == "events[0].correction: no correction 0 before this event (0 so far, counted from 0)"


def test_the_chat_sentence_becomes_a_correction_of_the_robots_region(server, tour_records) -> None:
    c = server.client()
    c.timeout = 300.0
    sid = _session(c)
    post_tour(c, sid, tour_records[: len(tour_records) // 2])
    here = c.get(f"/api/sessions/{sid}/region").json()["region"]
    said = c.post(f"/api/sessions/{sid}/utterances", json={"text": "No, this is the lab."})
    assert said.status_code == 200, said.text
    reply = said.json()
    assert reply["understood"] and reply["utterance"] is None, reply
    assert {k: reply["correction"][k] for k in ("index", "kind", "regions", "label")} == {
        "index": 0, "kind": "rename", "regions": [here], "label": "lab"}
    assert reply["message"].startswith(f"Noted for every particle: region {here} is the lab (correction 0).")
    region = next(r for r in c.get(f"/api/sessions/{sid}/regions").json() if r["region"] == here)
    assert region["top_label"] == "lab"
    lab = region["labels"]["lab"]

    negated = c.post(f"/api/sessions/{sid}/utterances", json={"text": "this is not the lab"}).json()
    assert negated["understood"] and negated["correction"]["kind"] == "not_label", negated
    assert negated["correction"]["label"] == "lab" and negated["correction"]["index"] == 1
    after = next(r for r in c.get(f"/api/sessions/{sid}/regions").json() if r["region"] == here)
    assert after["labels"].get("lab", 0.0) < lab / 5
    # Neither is an utterance; both are corrections, and undoing the negation gives back the renamed region.
    logged = [r["text"] for r in tour_records[: len(tour_records) // 2] if r["type"] == "utterance"]
    assert [u["text"] for u in c.get(f"/api/sessions/{sid}/utterances").json()] == logged
    assert [r["kind"] for r in c.get(f"/api/sessions/{sid}/corrections").json()] == ["rename", "not_label"]
    assert c.delete(f"/api/sessions/{sid}/corrections/1").status_code == 200
    back = next(r for r in c.get(f"/api/sessions/{sid}/regions").json() if r["region"] == here)
    assert back["labels"]["lab"] == lab
    # A negated sentence that names no place the map knows stays an utterance, rejected as before.
    other = c.post(f"/api/sessions/{sid}/utterances", json={"text": "no, this is the way"}).json()
    assert not other["understood"] and other["reason"] == "negation" and other["correction"] is None
