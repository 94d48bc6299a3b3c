"""mapping.corrections: a rename raises the label in every particle; merge, split and not_same hold in every particle
after every later node; an undo is the log without the correction (``semmap map``'s pipeline maps it again)."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from mapping.config import SemmapConfig
from mapping.corrections import ReplayNeeded
from mapping.errors import InputError
from mapping.events import AnyEvent, CorrectionEvent, CorrectionWithdrawEvent, event_from_record
from mapping.filter.particle import Particle
from mapping.map_export import semantic_map
from mapping.pipeline import map_path
from mapping.semantic_graph import SemanticGraphMapper
from one_room_tour import write_one_room_tour

DIGEST = "sha256:" + "0" * 64
CONFIG = SemmapConfig().for_run(particles=4, seed=0)
Make = Callable[[SemanticGraphMapper], list[AnyEvent]]


@pytest.fixture(scope="module")
def tour(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_one_room_tour(tmp_path_factory)


@pytest.fixture(scope="module")
def events(tour: Path) -> list[AnyEvent]:
    lines = (tour / "tour.jsonl").read_text().splitlines()
    out = [event_from_record(json.loads(x), line=i + 1) for i, x in enumerate(lines) if x.strip()]
    return [e for e in out if e is not None]


def _run(events: list[AnyEvent], make: Make, *, check: Callable[[SemanticGraphMapper], None] | None = None,
         withdrawn: tuple[int, ...] = ()) -> SemanticGraphMapper:
    """The tour with ``make(mapper)``'s events pushed halfway; ``check`` after every later node."""
    m = SemanticGraphMapper(CONFIG, withdrawn_corrections=withdrawn)
    half = len(events) // 2
    for e in events[:half]:
        m.push(e)
    for e in make(m):
        m.push(e)
    for e in events[half:]:
        if m.push(e) and check is not None:
            check(m)
    m.finish()
    if check is not None:
        check(m)
    return m


def _ml_nodes(m: SemanticGraphMapper, node: int) -> tuple[int, list[int]]:
    topo = m.ml_particle().topology
    r = topo.region_of[node]
    return r, list(topo.members[r])


def _two(kind: str) -> Make:
    def make(m: SemanticGraphMapper) -> list[AnyEvent]:
        (a, first), (b, second) = _ml_nodes(m, 2), _ml_nodes(m, 8)
        assert a != b
        return [CorrectionEvent(t=events_t(m), kind=kind, nodes=[first, second], regions=[a, b])]  # type: ignore[arg-type]
    return make


def events_t(m: SemanticGraphMapper) -> float:
    return float(m.nodes[-1].t)


def _p_label(p: Particle, node: int, label: str) -> float:
    return float(p.semantics.label_distribution(p.topology.region_of[node])[p.semantics.labels.index(label)])


def _rename(m: SemanticGraphMapper) -> list[AnyEvent]:
    r, nodes = _ml_nodes(m, 8)
    return [CorrectionEvent(t=events_t(m), kind="rename", nodes=[nodes], label="lab", regions=[r])]


def test_a_rename_raises_the_label_in_every_particle(events: list[AnyEvent]) -> None:
    base = _run(events, lambda m: [])
    renamed = _run(events, _rename)
    assert len(renamed.particles) == len(base.particles) == 4
    for p in renamed.particles:  # the top label everywhere (its synonyms "laboratory", "workshop" share the word)
        dist = p.semantics.label_distribution(p.topology.region_of[8])
        assert p.semantics.labels[int(np.argmax(dist))] == "lab" and _p_label(p, 8, "lab") > 0.25, p.id
    assert max(_p_label(p, 8, "lab") for p in base.particles) < 0.025


@pytest.mark.parametrize("kind", ["merge", "not_same"])
def test_a_constraint_holds_in_every_particle_after_every_later_node(events: list[AnyEvent], kind: str) -> None:
    def holds(m: SemanticGraphMapper) -> None:
        for p in m.particles:
            same = p.topology.region_of[2] == p.topology.region_of[8]
            assert same == (kind == "merge"), (kind, p.id, len(m.nodes))

    _run(events, _two(kind), check=holds)


def test_a_split_holds_in_every_particle_after_every_later_node(events: list[AnyEvent]) -> None:
    def make(m: SemanticGraphMapper) -> list[AnyEvent]:
        r, nodes = _ml_nodes(m, 8)
        return [CorrectionEvent(t=events_t(m), kind="split", nodes=[[n for n in nodes if n < 10],
                                                                    [n for n in nodes if n >= 10]], at_node=10, regions=[r])]

    def holds(m: SemanticGraphMapper) -> None:
        for p in m.particles:
            assert p.topology.region_of[9] != p.topology.region_of[10], (p.id, len(m.nodes))

    _run(events, make, check=holds)


def test_an_undo_needs_the_log_and_equals_never_corrected(events: list[AnyEvent], tour: Path, tmp_path: Path) -> None:
    def corrected_then_undone(m: SemanticGraphMapper) -> list[AnyEvent]:
        return [*_two("merge")(m), CorrectionWithdrawEvent(t=events_t(m), correction=0)]

    with pytest.raises(ReplayNeeded) as undone:
        _run(events, corrected_then_undone)
    assert undone.value.index == 0
    skipped = _run(events, corrected_then_undone, withdrawn=(0,))
    base = _run(events, lambda m: [])
    assert semantic_map(skipped, input_digest=DIGEST) == semantic_map(base, input_digest=DIGEST)
    # ``semmap map`` of a log that holds the correction and its undo maps it again without: the uncorrected map.
    copy = tmp_path / "tour"
    shutil.copytree(tour, copy)
    lines = (tour / "tour.jsonl").read_text().splitlines()
    half = len(lines) // 2
    t = json.loads(lines[half - 1])["t"]
    extra = [json.dumps({"t": t, "type": "correction", "kind": "merge", "nodes": [[0, 1], [6, 7]]}),
             json.dumps({"t": t, "type": "withdraw_correction", "correction": 0})]
    (copy / "tour.jsonl").write_text("\n".join([*lines[:half], *extra, *lines[half:]]) + "\n")
    cfg = SemmapConfig().for_run(particles=2, seed=0)
    with_undo, _ = map_path(copy, config=cfg)
    plain, _ = map_path(tour, config=cfg)
    assert semantic_map(with_undo, input_digest=DIGEST) == semantic_map(plain, input_digest=DIGEST)


@pytest.mark.parametrize(("record", "field", "reason"), [
    ({"kind": "merge", "nodes": [[1, 2]]}, "nodes", "a merge holds 2 node set(s), got 1"),
    ({"kind": "rename", "nodes": [[1, 2]]}, "label", "required for a rename"),
    ({"kind": "split", "nodes": [[1], [2]]}, "at_node", "required for a split"),
    ({"kind": "not_same", "nodes": [[1, 2], [2, 3]]}, "nodes", "the two node sets must be disjoint"),
    ({"kind": "merge", "nodes": [[1], []]}, "nodes[1]", "List should have at least 1 item after validation, not 0"),
])
def test_a_bad_correction_record_names_its_field(record: dict, field: str, reason: str) -> None:
    with pytest.raises(InputError) as err:
        event_from_record({"t": 1.0, "type": "correction", **record}, file="tour.jsonl", line=7)
    assert (err.value.field, err.value.reason) == (field, reason)


def test_a_not_label_lowers_the_label_in_every_particle(events: list[AnyEvent]) -> None:
    base = _run(events, lambda m: [])
    p0 = base.particles[0]
    top = p0.semantics.labels[int(np.argmax(p0.semantics.label_distribution(p0.topology.region_of[8])))]

    def make(m: SemanticGraphMapper) -> list[AnyEvent]:
        r, nodes = _ml_nodes(m, 8)
        return [CorrectionEvent(t=events_t(m), kind="not_label", nodes=[nodes], label=top, regions=[r])]

    negated = _run(events, make)
    for before, after in zip(base.particles, negated.particles):
        assert _p_label(after, 8, top) < _p_label(before, 8, top) / 10, (top, after.id)
    key_factors = negated.particles[0].semantics.label_factors("correction:0")
    assert [(w, rho) for _, _, w, rho in key_factors] == [(top, -0.99)]


def test_the_reader_names_the_line_of_an_undo_without_its_correction(tour: Path, tmp_path: Path) -> None:
    from mapping.io.tour_log import read_tour

    copy = tmp_path / "tour"
    shutil.copytree(tour, copy)
    lines = (tour / "tour.jsonl").read_text().splitlines()
    t = json.loads(lines[9])["t"]
    undo = json.dumps({"t": t, "type": "withdraw_correction", "correction": 0})
    (copy / "tour.jsonl").write_text("\n".join([*lines[:10], undo, undo, *lines[10:]]) + "\n")
    with pytest.raises(InputError) as err:
        list(read_tour(copy, label="tour.jsonl"))
    assert str(err.value) == "tour.jsonl:11: correction: no correction 0 before this event (0 so far, counted from 0)"
