"""Narration with room words outside the vocabulary (issue 5): "the cafeteria" is a new label value of the lounge
category, one value however often it is mentioned, the same in every particle with and without dedupe, and it
shows in the exported semantic map."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from mapping.config import LanguageConfig, ParticleConfig, PoseGraphConfig, SemmapConfig
from mapping.language.grounding import Narration, ground_parse
from mapping.language.labels import resolve_label
from mapping.language.parser import parse_utterance
from mapping.map_export import semantic_map
from mapping.filter.particle import Particle
from mapping.pipeline import map_path
from mapping.filter.pose_graph import PoseGraph
from mapping.semantic_layer import UniformSemantics
from mapping.semantic_map import SemanticMap
from mapping.semantics import FactorGraphSemantics, default_semantic_model
from mapping.filter.topology import Topology

RENAMED = {"office": "library", "workshop": "server room", "meeting room": "seminar room",
           "conference room": "seminar room"}
HALL = {"hallway": 0.8, "room": 0.1, "open_area": 0.1}
ROOM = {"room": 0.8, "hallway": 0.1, "open_area": 0.1}


def corridor_and_rooms(sem: FactorGraphSemantics | UniformSemantics) -> tuple[Particle, dict[str, int]]:
    """A hall along y = 0 (nodes 0-20, the robot at node 0 facing east), a room beside the robot and one down the hall."""
    topo = Topology()
    layout = {"hall": ([(float(x), 0.0) for x in range(21)], HALL),
              "near_room": ([(0.5, 3.0), (1.5, 3.0), (0.5, 4.0), (1.5, 4.0)], ROOM),
              "far_room": ([(14.5, 3.0), (15.5, 3.0), (14.5, 4.0), (15.5, 4.0)], ROOM)}
    poses: list[tuple[float, float]] = []
    ids: dict[str, int] = {}
    for name, (xy, app) in layout.items():
        ids[name] = topo.new_region()
        for x, y in xy:
            k = len(poses)
            topo.add_node(k, ids[name])
            sem.add_node(k, ids[name])
            sem.observe_appearance(k, "laser", app)
            poses.append((x, y))
    est = np.column_stack([np.array(poses), np.zeros(len(poses))])
    return Particle(id=0, topology=topo, poses=PoseGraph(config=PoseGraphConfig()), semantics=sem, est=est), ids


def test_resolve_names_the_new_word_and_never_changes_the_layer() -> None:
    sem = FactorGraphSemantics()
    token = sem.state_token()
    lab = resolve_label(sem, "the big cafeteria")
    assert lab is not None and (lab.label, lab.via, lab.category) == ("cafeteria", "new", "lounge")
    assert lab.index == sem.labels.index("lounge")  # weighed as its category's first word until it grows
    assert sem.state_token() == token and "cafeteria" not in sem.labels
    sem.observe_label(0, lab.label, 0.8, key="u")
    again = resolve_label(sem, "the cafeteria")
    assert again is not None and again.label == "cafeteria" and again.index == sem.labels.index("cafeteria")
    assert again.via == "contained"  # now a label of the layer, found like any vocabulary word
    word = resolve_label(sem, "Cafeteria")
    assert word is not None and (word.label, word.via) == ("cafeteria", "vocabulary")


def test_one_value_for_every_mention() -> None:
    p, ids = corridor_and_rooms(FactorGraphSemantics())
    sem = p.semantics
    n_labels = len(sem.labels)
    narration = Narration(LanguageConfig())
    far_node = p.topology.members[ids["far_room"]][0]
    first = narration.hear([p], "this is the cafeteria", node=far_node)
    assert first.groundings[p.id][0].label == "cafeteria"
    assert len(sem.labels) == n_labels + 1
    k = sem.labels.index("cafeteria")
    assert int(np.argmax(sem.label_distribution(ids["far_room"]))) == k
    before = sem.label_distribution(ids["far_room"])[k]
    second = narration.hear([p], "the cafeteria is down the hall", node=0)
    assert len(sem.labels) == n_labels + 1  # no second value
    g = second.groundings[p.id][0]
    assert g.label == "cafeteria" and g.skipped is None and ids["far_room"] in g.regions
    assert sem.label_distribution(ids["far_room"])[k] > before  # both factors are about one value
    assert sem.label_distribution(ids["near_room"])[k] < 0.5


def test_uniform_layer_still_grounds_a_new_word() -> None:
    p, ids = corridor_and_rooms(UniformSemantics())
    lab = resolve_label(p.semantics, "the cafeteria")
    assert lab is not None and (lab.label, lab.via) == ("lounge", "nearest_category")  # it cannot grow
    out = ground_parse(p, parse_utterance("this is the cafeteria"), node=0, key="u", cfg=LanguageConfig())
    assert out[0].label == "lounge" and out[0].skipped is None
    out = ground_parse(p, parse_utterance("the cafeteria is down the hall"), node=0, key="v", cfg=LanguageConfig())
    assert out[0].skipped is None
    assert p.semantics.labels == UniformSemantics().labels


@pytest.fixture(scope="module")
def renamed_tour(tmp_path_factory: pytest.TempPathFactory, small_tour: Callable[[int], Path]) -> Path:
    """A small simulated tour whose utterances say words outside the vocabulary: "cafeteria" for the lounge words,
    "library" for "office", "server room" for "workshop" (there a landmark only), "seminar room" for the meeting
    and conference rooms."""
    out = tmp_path_factory.mktemp("tour") / "renamed"
    shutil.copytree(small_tour(3), out)
    lounge = default_semantic_model().categories["lounge"]
    lines = []
    for line in (out / "tour.jsonl").read_text().splitlines():
        ev = json.loads(line)
        if ev.get("type") == "utterance":
            text = ev["text"]
            for w in sorted(lounge, key=len, reverse=True):
                text = text.replace(w, "cafeteria")
            for old, new in RENAMED.items():
                text = text.replace(old, new)
            ev["text"] = text
        lines.append(json.dumps(ev))
    (out / "tour.jsonl").write_text("\n".join(lines) + "\n")
    return out


def _run(tour: Path, dedupe: bool, language: LanguageConfig):  # type: ignore[no-untyped-def]
    language = language.model_copy(update={"dedupe_grounding": dedupe})
    cfg = SemmapConfig().model_copy(update={"particles": ParticleConfig(count=6, seed=0), "language": language})
    mapper, digest = map_path(tour, config=cfg)
    return mapper, digest


@pytest.mark.parametrize("language", [LanguageConfig(), LanguageConfig(egocentric_place=True, weigh_particles=True)],
                         ids=["default", "place_and_weigh"])
def test_a_tour_with_new_words_dedupes_exactly_and_exports_them(
        renamed_tour: Path, language: LanguageConfig) -> None:
    texts = [h.text for h in _run(renamed_tour, True, language)[0].narration.heard.values()]
    assert any("cafeteria" in t for t in texts) and any("the server room" in t for t in texts)
    on, digest = _run(renamed_tour, True, language)
    off, _ = _run(renamed_tour, False, language)
    models = {id(p.semantics.model) for p in on.particles + off.particles}
    labels = {p.semantics.labels for p in on.particles + off.particles}
    assert len(labels) == 1 and len(models) == 1  # every particle holds the same grown model object
    grown = set(next(iter(labels))) - set(default_semantic_model().label_names)
    assert {"cafeteria", "library"} <= grown
    for p_on, p_off in zip(on.particles, off.particles):
        assert (p_on.log_weight, p_on.cumulative) == (p_off.log_weight, p_off.cumulative)
        assert p_on.topology.region_of == p_off.topology.region_of
        for r in p_off.topology.regions():
            assert np.array_equal(p_on.semantics.label_distribution(r), p_off.semantics.label_distribution(r))
            assert np.array_equal(p_on.semantics.category_distribution(r),
                                  p_off.semantics.category_distribution(r))
        assert p_on.semantics.state_token() == p_off.semantics.state_token()
    doc = semantic_map(on, input_digest=digest)
    again = SemanticMap.from_json(doc.to_json())  # the contract's validation
    assert any(reg.labels.get("cafeteria", 0.0) > 0.05 for reg in again.regions)
    assert all(set(reg.labels) <= set(on.ml_particle().semantics.labels) for reg in again.regions)


def test_withdrawing_the_utterance_that_grew_a_word_drops_the_value() -> None:
    p, ids = corridor_and_rooms(FactorGraphSemantics())
    sem = p.semantics
    narration = Narration(LanguageConfig())
    narration.hear([p], "the office is down the hall", node=0)
    before = {r: (sem.label_distribution(r), sem.category_distribution(r)) for r in p.topology.regions()}
    narration.hear([p], "the cafeteria is down the hall", node=0)
    assert "cafeteria" in sem.labels
    narration.hear([p], "hello robot", node=0)  # re-grounds both allocentric utterances: the value stays
    assert sem.labels.count("cafeteria") == 1
    narration.withdraw([p], "utterance:1")
    assert sem.labels == default_semantic_model().label_names
    narration.reground([p])
    for r, (lab, cat) in before.items():
        np.testing.assert_allclose(sem.label_distribution(r), lab, rtol=0, atol=1e-12)
        np.testing.assert_allclose(sem.category_distribution(r), cat, rtol=0, atol=1e-12)
