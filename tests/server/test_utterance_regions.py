"""The chat history's region ids are the current map's (issue 19; the tour page's chat history).

``GET /api/sessions/{id}/utterances`` names, per clause, the regions its label factors sit in; the provenance route
(``GET .../regions/{r}/provenance``) lists the same utterance under each of those regions of the ML particle. On a
three-room tour a region is split after an egocentric utterance was grounded in it (the utterance's side of the cut
gets the new id), so ids kept from the moment it was heard differ from the map's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from service_helpers import post_tour


@pytest.fixture(scope="module")
def three_room_records(tmp_path_factory: pytest.TempPathFactory) -> list[dict]:
    """A simulated tour through three rooms of generated floor 1 (guide speaking in each)."""
    import json

    from mapping.config import SimulationConfig
    from mapping.simulation.generated_floor import generated_floor
    from mapping.simulation.simulator import simulate_tour

    out: Path = tmp_path_factory.mktemp("three_rooms") / "tour"
    tour = simulate_tour(generated_floor(seed=1), config=SimulationConfig(tour_rooms=3), rng=np.random.default_rng(1))
    tour.write(out)
    return [json.loads(ln) for ln in (out / "tour.jsonl").read_text().splitlines() if ln.strip()]


def test_listed_regions_are_where_the_provenance_puts_each_utterance(server, three_room_records) -> None:
    c = server.client()
    c.timeout = 300.0
    sid = c.post("/api/sessions", json={"particles": 2, "seed": 0}).json()["id"]
    post_tour(c, sid, three_room_records)
    rows = c.get(f"/api/sessions/{sid}/utterances").json()
    regions = [r["region"] for r in c.get(f"/api/sessions/{sid}/regions").json()]
    held: dict[int, set[int]] = {}  # utterance → the regions whose provenance lists it
    for region in regions:
        answer = c.get(f"/api/sessions/{sid}/regions/{region}/provenance")
        assert answer.status_code == 200, answer.text
        for f in answer.json()["factors"]:
            if f["kind"] == "utterance":
                held.setdefault(f["utterance"], set()).add(region)
    egocentric = [r for r in rows if r["parse"] and r["parse"]["kind"] == "egocentric" and r["grounding"]]
    assert egocentric, "the tour has a grounded egocentric utterance"
    for r in rows:
        listed = {int(k) for g in r["grounding"] or [] for k in g["regions"]}
        assert listed == held.get(r["utterance"], set()), (r["utterance"], r["text"], listed, held.get(r["utterance"]))
    assert any(held.get(r["utterance"]) for r in egocentric), "an egocentric label sits in some region"
