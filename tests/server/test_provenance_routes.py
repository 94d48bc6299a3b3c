"""``GET /api/sessions/{id}/regions/{r}/provenance`` on a real server (issue 20 item 3).

The server's answer is checked against the session's mapper rebuilt in this process from its export (a session
maps exactly like ``semmap map`` on the same input): each factor's reported effect must be the change its removal
makes to the region's posterior, recomputed here with the semantic layer on the replayed ML particle.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from service_helpers import narrated_session, replay_export

from mapping.semantic_graph import SemanticGraphMapper

PARTICLES = 6
SAID = "this is the kitchen"


@pytest.fixture
def mapped(server, tour_records) -> tuple[Any, str, SemanticGraphMapper]:
    """A finished session of the test tour with "this is the kitchen" said halfway, and its replayed mapper."""
    c = server.client()
    sid = narrated_session(c, tour_records, particles=PARTICLES, said=SAID)
    return c, sid, replay_export(c.get(f"/api/sessions/{sid}/export").text)


def _dist(layer: Any, region: int) -> tuple[dict[str, float], dict[str, float]]:
    return (dict(zip(layer.categories, map(float, layer.category_distribution(region)))),
            dict(zip(layer.labels, map(float, layer.label_distribution(region)))))  # fmt: skip


def _logit(d: dict[str, float], k: str) -> float:
    return float(np.log(d[k]) - np.log(sum(v for n, v in d.items() if n != k)))


def test_kitchen_utterance_is_listed_with_a_positive_effect(mapped) -> None:
    c, sid, mapper = mapped
    index, node = next((i, n) for i, (e, n) in enumerate(mapper.utterances) if e.text == SAID)
    ml = mapper.ml_particle()
    region = ml.topology.region_of[node]
    answer = c.get(f"/api/sessions/{sid}/regions/{region}/provenance").json()
    assert answer["region"] == region and answer["particle"] == ml.id
    assert answer["nodes"] == sorted(ml.topology.members[region]) and node in answer["nodes"]
    said = [f for f in answer["factors"] if f["kind"] == "utterance" and f["utterance"] == index]
    assert len(said) == 1, answer["factors"]
    f = said[0]
    assert f["text"] == SAID and f["parse"] == "egocentric" and f["key"] == f"utterance:{index}"
    assert f["grounding"] and all(g["word"] == "kitchen" and g["node"] in answer["nodes"] for g in f["grounding"])
    assert 0 < f["grounding_probability"] <= 1
    assert f["effect"]["labels"]["kitchen"] > 0
    # Appearance factors are there too, naming their nodes and sources.
    app = [f for f in answer["factors"] if f["kind"] == "appearance"]
    assert app and all(f["node"] in answer["nodes"] and f["source"] in ("laser", "camera") for f in app)


def test_each_effect_is_the_change_its_removal_makes(mapped) -> None:
    c, sid, mapper = mapped
    ml = mapper.ml_particle()
    layer = ml.semantics
    checked = 0
    for region in sorted(r for r, m in ml.topology.members.items() if m):
        answer = c.get(f"/api/sessions/{sid}/regions/{region}/provenance").json()
        cat, lab = _dist(layer, region)
        assert answer["category"] == pytest.approx(cat, abs=1e-12) and answer["labels"] == pytest.approx(lab, abs=1e-12)
        keys = {k for n in ml.topology.members[region] for k, _ in layer.labels_at(n)}
        assert {f["key"] for f in answer["factors"] if f["kind"] == "utterance"} == keys
        outputs = {(n, s, b) for n in ml.topology.members[region] for s, b in layer._evidence.get(n, {})}
        assert {(f["node"], f["source"], f["builtin"]) for f in answer["factors"] if f["kind"] == "appearance"} == outputs
        for f in answer["factors"]:
            if f["kind"] == "utterance":
                gone = layer.copy()
                gone.retract(f["key"])
            else:
                gone = layer.without_appearance(f["node"], f["source"], f["builtin"])
            cat0, lab0 = _dist(gone, region)
            e = f["effect"]
            for full, without, got in ((cat, cat0, e["category"]), (lab, lab0, e["labels"])):
                assert set(got) == set(full) | set(without)
                for k, v in got.items():
                    assert v == pytest.approx(full.get(k, 0.0) - without.get(k, 0.0), abs=1e-9)
            assert e["top_category"] == max(cat, key=cat.__getitem__) and e["top_label"] == max(lab, key=lab.__getitem__)
            assert e["top_category_log_odds"] == pytest.approx(
                _logit(cat, e["top_category"]) - _logit(cat0, e["top_category"]), abs=1e-9)
            assert e["top_label_log_odds"] == pytest.approx(
                _logit(lab, e["top_label"]) - _logit(lab0, e["top_label"]), abs=1e-9)
            checked += 1
    assert checked > 0


def test_unknown_region_is_404_naming_it(mapped) -> None:
    c, sid, mapper = mapped
    regions = sorted(r for r, m in mapper.ml_particle().topology.members.items() if m)
    r = c.get(f"/api/sessions/{sid}/regions/9999/provenance")
    assert r.status_code == 404
    assert r.json() == {"detail": f"region: 9999 is not a region of the ML particle (its regions: "
                                  f"{', '.join(map(str, regions))})"}  # fmt: skip
