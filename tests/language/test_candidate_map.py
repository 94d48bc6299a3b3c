"""Candidate regions in the map (issue 19 item 3): a room seen through its door, never entered, takes the label of
an allocentric description in its own belief (category prior, no nodes), and the exported semantic map carries it
as the ``candidate_regions`` extension, which the contract's reader reads back.

A whole mapper run on a short generated world (tests/language/test_candidate_regions.py's layout: a corridor, a lab
north of it through a door, a doorless room, a room south of it), scanned with the simulator's ray caster while the
robot drives the corridor west to east and never enters a room; at the corridor's east end the guide says "the lab
is through the door on the left".
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from mapping.config import LanguageConfig, ParticleConfig, SemmapConfig
from mapping.errors import InputError
from mapping.events import AnyEvent, OdometryEvent, UtteranceEvent
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantic_map import SemanticMap, read_map, write_map
from mapping.semantics import FactorGraphSemantics

from test_candidate_regions import HALL, LAB, ROOM, Tour, inside, layout, narration, scan_at

DIGEST = "sha256:" + "0" * 64
TEXT = "the lab is through the door on the left"


def corridor_events() -> list[AnyEvent]:
    """Odometry and a scan every 0.25 m along the corridor (y = 1, facing east, x 1 → 10), then the utterance."""
    occ, out, t = layout(), [], 0.0
    for x in np.arange(1.0, 10.01, 0.25):
        out.append(OdometryEvent(t=t, x=float(x), y=1.0, theta=0.0))
        out.append(scan_at(occ, (float(x), 1.0, 0.0), t + 0.01))
        t += 1.0
    out.append(UtteranceEvent(t=t - 0.5, text=TEXT))
    return out


def mapped(candidates: bool) -> SemanticMap:
    cfg = SemmapConfig(particles=ParticleConfig(count=2, seed=0),
                       language=LanguageConfig(enabled=True, candidate_regions=candidates))
    mapper = SemanticGraphMapper(cfg)
    mapper.run(corridor_events())
    return semantic_map(mapper, input_digest=DIGEST)


@pytest.fixture(scope="module")
def with_candidates() -> SemanticMap:
    return mapped(True)


def test_the_room_seen_through_the_door_takes_the_label_and_the_map_carries_it(with_candidates: SemanticMap) -> None:
    doc = with_candidates
    assert all(r.nodes for r in doc.regions) and len(doc.nodes) >= 8  # the robot stayed in the corridor
    lab = [c for c in doc.candidate_regions if inside(c.centroid, LAB)]
    assert len(lab) == 1
    c = lab[0]
    assert max(c.labels, key=lambda w: c.labels[w]) == "lab"
    assert max(c.category, key=lambda k: c.category[k]) == "lab"
    # The label came from the clause: with no factor the same place is at the prior, where "lab" is far lower.
    sem = FactorGraphSemantics()
    _, prior = sem.unvisited_distributions(())
    assert c.labels["lab"] > 2 * float(prior[sem.labels.index("lab")])
    # No mapped region is pushed to "lab" (the clause's referent is the room seen, not the corridor).
    assert all(max(r.labels, key=lambda w: r.labels[w]) != "lab" for r in doc.regions)


def test_without_the_option_no_place_in_the_map_holds_the_lab() -> None:
    doc = mapped(False)
    assert doc.candidate_regions == []
    # the contract's document, byte for byte, however it is dumped
    assert "candidate_regions" not in doc.to_dict() and "candidate_regions" not in doc.model_dump()
    assert "candidate_regions" not in json.loads(doc.model_dump_json())
    assert all(max(r.labels, key=lambda w: r.labels[w]) != "lab" for r in doc.regions)


def test_a_map_with_candidate_regions_round_trips_through_the_contracts_reader(with_candidates: SemanticMap,
                                                                              tmp_path: Path) -> None:
    doc = with_candidates
    assert doc.candidate_regions
    text = doc.to_json()
    assert "candidate_regions" in json.loads(text)
    assert SemanticMap.from_json(text) == doc
    path = write_map(tmp_path / "map.json", doc)
    back = read_map(path)
    assert back == doc and back.to_json() == text
    # The reader checks the extension like a region: a category that does not sum to 1 names its field.
    bad = json.loads(text)
    cat = bad["candidate_regions"][0]["category"]
    first = next(iter(cat))
    cat[first] += 0.1
    with pytest.raises(InputError, match=r"candidate_regions\[0\]\.category"):
        SemanticMap.from_dict(bad, source="map.json")


def _south_room_tour() -> tuple[Tour, int]:
    """The corridor to x = 8, the room south of it entered (a mapped region beside the unentered lab), then on to
    x = 10 in a region of its own: returns the tour and the node the words are said at."""
    tour = Tour()
    tour.drive([(float(x), 1.0, 0.0) for x in range(1, 9)], HALL)
    tour.drive([(11.5, 0.5, -math.pi / 2), (11.5, -0.5, -math.pi / 2), (11.5, -1.5, -math.pi / 2),
                (11.5, -2.5, -math.pi / 2)], ROOM)
    tour.drive([(9.0, 1.0, 0.0), (10.0, 1.0, 0.0)], HALL)
    return tour, len(tour.nodes) - 1


def _factors(**language: object) -> tuple[tuple[tuple[bool, int, str, float], ...], list[float]]:
    """The label factors of "the lab is near us" said at the corridor's east end, and its P(Φ = 1) on the lab."""
    tour, here = _south_room_tour()
    said = narration(tour, **language)
    heard = said.hear([tour.particle], "the lab is near us", node=here)
    lab = [rho for g in heard.groundings[0] for c, rho in g.candidates if inside(c.centroid, LAB)]
    return tour.particle.semantics.label_factors(heard.key), lab


def test_separate_candidates_leave_the_mapped_regions_factors_as_without_candidates() -> None:
    off, none = _factors()
    shared, lab_shared = _factors(candidate_regions=True)
    separate, lab_separate = _factors(candidate_regions=True, candidate_separate=True)
    assert off and not none  # without candidates the corridor and the south room take the clause (wrong regions)
    assert shared != off  # sharing the mass with the candidate changes the mapped regions' factors ...
    assert separate == off  # ... the separate mode does not
    assert lab_separate and max(lab_separate) == pytest.approx(max(lab_shared))  # the lab gets the same mass
