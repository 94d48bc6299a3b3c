"""Hypotheses, "where is X" and the robot's region over all particles, on a real server (issue 20).

The server's answers are checked against a brute-force computation over the particles of the same mapper, run in
this process on the session's exported records (a session maps exactly like ``semmap map`` on the same input).
"""

from __future__ import annotations

from typing import Any

import pytest
from service_helpers import narrated_session, replay_export

from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantic_map import SemanticMap

PARTICLES = 6


def _partition(members: dict[int, list[int]]) -> frozenset[frozenset[int]]:
    return frozenset(frozenset(m) for m in members.values() if m)


@pytest.fixture
def mapped(server, tour_records) -> tuple[Any, str, SemanticGraphMapper]:
    """A finished session of the test tour with "this is the kitchen" said halfway, and its replayed mapper."""
    c = server.client()
    sid = narrated_session(c, tour_records, particles=PARTICLES, said="this is the kitchen")
    return c, sid, replay_export(c.get(f"/api/sessions/{sid}/export").text)


def test_hypotheses_are_distinct_topologies_with_pooled_weights(mapped) -> None:
    c, sid, mapper = mapped
    w = mapper.weights()
    # Brute force: group particles by their node partition and their region edges as pairs of node sets.
    groups: dict[tuple, float] = {}
    for p, wi in zip(mapper.particles, w):
        sets = {r: frozenset(m) for r, m in p.topology.members.items() if m}
        key = (_partition(p.topology.members), frozenset(frozenset((sets[a], sets[b])) for a, b in p.topology.adjacency()))
        groups[key] = groups.get(key, 0.0) + float(wi)
    expected = sorted(groups.values(), reverse=True)
    answer = c.get(f"/api/sessions/{sid}/hypotheses", params={"k": 50}).json()
    assert answer["distinct"] == len(groups)
    # The tour is one where the particles disagree, and some agree: pooling is exercised both ways.
    assert 2 <= len(groups) < PARTICLES
    probs = [h["probability"] for h in answer["hypotheses"]]
    assert probs == pytest.approx(expected, abs=1e-12)
    assert sum(probs) <= 1 + 1e-9 and answer["total_probability"] == pytest.approx(sum(probs))
    seen = set()
    for h in answer["hypotheses"]:
        doc = SemanticMap.from_dict(h["map"])  # each one is a valid semantic-map document
        members = {r.id: r.nodes for r in doc.regions}
        sets = {r: frozenset(m) for r, m in members.items()}
        key = (_partition(members), frozenset(frozenset((sets[a], sets[b])) for a, b in doc.region_edges))
        assert key in groups and key not in seen  # distinct maps
        seen.add(key)
        assert groups[key] == pytest.approx(h["probability"], abs=1e-12)
        assert {p.id for p in doc.particles} == set(h["particles"])
    top = answer["hypotheses"][0]["diff"]
    assert top == {"regions_only_here": [], "regions_only_in_top": [], "joined": [], "divided": [],
                   "closures_only_here": [], "closures_only_in_top": []}  # fmt: skip
    # k bounds the list; the probabilities shown then sum to less.
    first = c.get(f"/api/sessions/{sid}/hypotheses", params={"k": 1}).json()
    assert len(first["hypotheses"]) == 1 and first["total_probability"] == pytest.approx(expected[0])
    assert c.get(f"/api/sessions/{sid}/hypotheses", params={"k": 0}).json() == {
        "detail": "k: Input should be greater than or equal to 1"
    }


def test_where_and_region_match_brute_force_over_particles(mapped) -> None:
    c, sid, mapper = mapped
    w = [float(v) for v in mapper.weights()]
    where = c.get(f"/api/sessions/{sid}/where", params={"label": "kitchen"}).json()
    mass: dict[frozenset[int], float] = {}
    for p, wi in zip(mapper.particles, w):
        j = p.semantics.labels.index("kitchen")
        for r, m in p.topology.members.items():
            mass[frozenset(m)] = mass.get(frozenset(m), 0.0) + wi * float(p.semantics.label_distribution(r)[j])
    got = {frozenset(pl["nodes"]): pl["p"] for pl in where["places"]}
    assert got.keys() == mass.keys()
    for s, v in mass.items():
        assert got[s] == pytest.approx(v, abs=1e-12)
    ps = [pl["p"] for pl in where["places"]]
    assert ps == sorted(ps, reverse=True)
    assert where["evidence"] is True and where["heard"] == 1 and "p = " in where["answer"]
    # The ML particle's ranking stays as "regions" (one per region of GET .../regions).
    assert len(where["regions"]) == len(c.get(f"/api/sessions/{sid}/regions").json())
    # Which region am I in: the newest node's region, pooled by node set.
    newest = len(mapper.nodes) - 1
    dist: dict[frozenset[int], float] = {}
    for p, wi in zip(mapper.particles, w):
        s = frozenset(p.topology.members[p.topology.region_of[newest]])
        dist[s] = dist.get(s, 0.0) + wi
    region = c.get(f"/api/sessions/{sid}/region/distribution").json()
    assert region["node"] == newest
    assert {frozenset(r["nodes"]): r["p"] for r in region["regions"]} == pytest.approx(dist, abs=1e-12)
    assert sum(r["p"] for r in region["regions"]) == pytest.approx(1.0)


def test_where_without_evidence_and_typed_questions(mapped, tour_records) -> None:
    c, sid, _ = mapped
    stored = c.get(f"/api/sessions/{sid}").json()["events"]
    said = [r["text"] for r in tour_records if r["type"] == "utterance"]  # the tour's own narration
    assert said and not any("lab" in t.split() for t in said)
    lab = c.get(f"/api/sessions/{sid}/where", params={"label": "lab"}).json()
    assert lab["evidence"] is False and lab["heard"] == 0 and lab["places"]
    assert lab["answer"].startswith('No evidence for "lab": no utterance has named it.')
    unknown = c.get(f"/api/sessions/{sid}/where", params={"label": "spaceship"})
    assert unknown.status_code == 422 and unknown.json()["detail"].startswith("label: 'spaceship' is not in the vocabulary")
    asked = c.post(f"/api/sessions/{sid}/questions", json={"text": "Where is the kitchen?"}).json()
    assert asked["kind"] == "where_is" and asked["label"] == "kitchen" and asked["where"]["evidence"] is True
    best = asked["where"]["places"][0]
    assert f"p = {best['p']:.2f}" in asked["answer"]
    never = c.post(f"/api/sessions/{sid}/questions", json={"text": "where's the lab?"}).json()
    assert never["answer"].startswith('No evidence for "lab"')
    alien = c.post(f"/api/sessions/{sid}/questions", json={"text": "where is the spaceship?"}).json()
    assert alien["answer"] == 'No evidence for "spaceship": it is not a label this map knows.' and alien["where"] is None
    here = c.post(f"/api/sessions/{sid}/questions", json={"text": "which region am I in?"}).json()
    assert here["kind"] == "which_region" and here["answer"].startswith("You are in ")
    assert sum(r["p"] for r in here["region"]["regions"]) == pytest.approx(1.0)
    statement = c.post(f"/api/sessions/{sid}/questions", json={"text": "this is the kitchen"})
    assert statement.status_code == 422 and statement.json()["detail"].startswith("text: not a question the map answers")
    # Questions are reads: nothing was stored.
    assert c.get(f"/api/sessions/{sid}").json()["events"] == stored
