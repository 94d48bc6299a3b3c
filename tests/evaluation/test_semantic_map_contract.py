"""The semantic-map contract: exact JSON round trip and validation errors that name the field."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest

from mapping.errors import InputError
from mapping.semantic_map import (
    SCHEMA,
    SemanticMap,
    input_digest,
    normalised_distribution,
    read_map,
    write_map,
)


def doc() -> dict[str, Any]:
    return {
        "schema": SCHEMA,
        "frame": "odom at the first node",
        "provenance": {
            "version": "0.1.0",
            "seed": 3,
            "particles": 2,
            "config": {"nodes": {"spacing": 1.0}},
            "input": "sha256:" + "ab" * 32,
        },
        "nodes": [
            {"id": 0, "t": 12.5, "pose": [0.0, 0.0, 0.0], "region": 3},
            {"id": 1, "t": 13.1, "pose": [1.0000000000000002, -0.1, 0.3], "region": 3},
            {"id": 2, "t": 14.7, "pose": [2.0, 0.1, 1e-17], "region": 4},
        ],
        "regions": [
            {
                "id": 3,
                "nodes": [0, 1],
                "category": {"hallway": 0.1, "office": 0.7, "lab": 0.2},
                "labels": {"office": 0.6, "study": 0.4},
            },
            {"id": 4, "nodes": [2], "category": {"hallway": 0.3, "office": 0.3, "lab": 0.4}, "labels": {"lab": 1.0}},
        ],
        "region_edges": [[3, 4]],
        "particles": [
            {"id": 1, "weight": 0.75, "log_weight": -310.2, "regions": 2},
            {"id": 0, "weight": 0.25, "log_weight": -312.0, "regions": 3},
        ],
    }


def test_json_round_trip_is_exact(tmp_path: Path) -> None:
    m = SemanticMap.from_dict(doc())
    text = m.to_json()
    again = SemanticMap.from_json(text)
    assert again == m
    assert again.to_json() == text
    assert json.loads(text)["schema"] == "semmap.semantic-map/1"
    assert json.loads(text)["nodes"][1]["pose"][0] == 1.0000000000000002  # no float drift
    path = write_map(tmp_path / "map.json", m)
    assert read_map(path) == m
    assert path.read_text() == text


def test_region_edges_and_pose_come_back_as_tuples() -> None:
    m = SemanticMap.from_dict(doc())
    assert m.region_edges == [(3, 4)]
    assert m.nodes[2].pose == (2.0, 0.1, 1e-17)
    assert m.node_regions() == {0: 3, 1: 3, 2: 4}
    assert m.region(3).most_likely_category() == "office"


def _set(path: str, value: Any) -> Any:
    def mutate(d: dict[str, Any]) -> None:
        keys = [int(k) if k.isdigit() else k for k in path.split("/")]
        obj = d
        for k in keys[:-1]:
            obj = obj[k]
        if value is KeyError:
            del obj[keys[-1]]
        else:
            obj[keys[-1]] = value

    return mutate


CASES = [
    (_set("regions/0/category/office", 0.6), "regions[0].category: sums to 0.9, not 1 (tolerance 1e-06)"),
    (_set("regions/1/labels/lab", -1.0), "regions[1].labels: 'lab' has negative mass -1.0"),
    (_set("regions/1/labels", {}), "regions[1].labels: empty distribution"),
    (_set("region_edges", [[4, 3]]), "region_edges[0]: [4, 3] is not an unordered pair written [min, max]"),
    (_set("region_edges", [[3, 9]]), "region_edges[0][1]: region 9 is not in regions"),
    (_set("region_edges", [[3, 4], [3, 4]]), "region_edges[1]: [3, 4] is out of order or repeated after [3, 4]"),
    (_set("nodes/2/region", 3), "regions[1].nodes[0]: node 2 says region 3, not 4"),
    (_set("nodes/2/region", 7), "nodes[2].region: region 7 is not in regions"),
    (_set("regions/1/nodes", [2, 0]), "regions[1].nodes[1]: node 0 is already in region 3"),
    (_set("regions/1/nodes", [2, 5]), "regions[1].nodes[1]: node 5 is not in nodes"),
    (_set("regions/0/nodes", [0]), "nodes[1].region: node 1 is listed by no region"),
    (_set("nodes/1/id", 0), "nodes[1].id: duplicate node id 0 (also nodes[0])"),
    (_set("nodes/0/t", KeyError), "nodes[0].t: missing"),
    (_set("nodes/0/pose", [0.0, 0.0]), "nodes[0].pose[2]: missing"),
    (_set("schema", "semmap.semantic-map/0"), "schema: Input should be 'semmap.semantic-map/1'"),
    (_set("provenance/input", "md5:00"), "provenance.input: String should match pattern '^sha256:[0-9a-f]{64}$'"),
    (
        _set("particles/0/log_weight", -400.0),
        "particles[0]: particle 1 is not the exported one (highest log_weight, lowest id): 0",
    ),
    (_set("particles/1/weight", 0.5), "particles: weights sum to 1.25, not 1"),
    (_set("provenance/particles", 10), "particles: lists 2 particles but provenance.particles is 10"),
    (_set("particles/0/regions", 5), "particles[0].regions: is 5 but the map has 2 regions"),
    (_set("extra", 1), "extra: Extra inputs are not permitted"),
]


@pytest.mark.parametrize(("mutate", "message"), CASES, ids=[c[1].split(":")[0] for c in CASES])
def test_validation_errors_name_the_field(mutate: Any, message: str) -> None:
    d = copy.deepcopy(doc())
    mutate(d)
    with pytest.raises(InputError) as info:
        SemanticMap.from_dict(d, source="run/map.json")
    assert str(info.value) == f"run/map.json: {message}"


def test_exported_particle_ties_go_to_lowest_id() -> None:
    d = doc()
    d["particles"] = [
        {"id": 0, "weight": 0.5, "log_weight": -1.0, "regions": 2},
        {"id": 1, "weight": 0.5, "log_weight": -1.0, "regions": 2},
    ]
    assert SemanticMap.from_dict(d).particles[0].id == 0
    d["particles"].reverse()
    with pytest.raises(InputError, match=r"particles\[0\]: particle 1 is not the exported one"):
        SemanticMap.from_dict(d)


def test_bad_json_names_line(tmp_path: Path) -> None:
    p = tmp_path / "map.json"
    p.write_text('{\n  "schema": \n}')
    with pytest.raises(InputError) as info:
        read_map(p)
    assert info.value.line == 3 and info.value.file == str(p)


def test_non_finite_distribution_rejected() -> None:
    text = SemanticMap.from_dict(doc()).to_json().replace('"lab": 1.0', '"lab": NaN')
    with pytest.raises(InputError, match=r"regions\[1\]\.labels: 'lab' is not a finite number"):
        SemanticMap.from_json(text, source="m.json")


def test_normalised_distribution_drops_negligible_mass_and_sums_to_one() -> None:
    d = normalised_distribution({"office": 3.0, "study": 1.0, "hall": 1e-9}, min_mass=1e-6)
    assert list(d) == ["office", "study"]
    assert d == {"office": 0.75, "study": 0.25}
    with pytest.raises(ValueError, match="no positive"):
        normalised_distribution({"a": 0.0})


def test_input_digest_is_sha256_of_bytes(tmp_path: Path) -> None:
    p = tmp_path / "tour.jsonl"
    p.write_bytes(b"abc")
    # sha256("abc"), FIPS 180-2 test vector.
    assert input_digest([p]) == "sha256:ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"


def test_python_construction_and_particle_order() -> None:
    from pydantic import ValidationError

    from mapping.semantic_map import MapNode, MapRegion, ParticleSummary, Provenance, exported_first

    ps = exported_first(
        [
            ParticleSummary(id=2, weight=0.2, log_weight=-5.0, regions=1),
            ParticleSummary(id=1, weight=0.5, log_weight=-2.0, regions=1),
            ParticleSummary(id=0, weight=0.3, log_weight=-2.0, regions=1),
        ]
    )
    assert [p.id for p in ps] == [0, 1, 2]
    prov = Provenance(version="0.1.0", seed=0, particles=3, config={}, input="sha256:" + "f" * 64)
    m = SemanticMap(
        provenance=prov,
        nodes=[MapNode(id=0, t=1.0, pose=(0.0, 0.0, 0.0), region=0)],
        regions=[MapRegion(id=0, nodes=[0], category={"office": 1.0}, labels={"office": 1.0})],
        region_edges=[],
        particles=ps,
    )
    assert m.schema_ == SCHEMA and SemanticMap.from_json(m.to_json()) == m
    with pytest.raises(ValidationError, match=r"region_edges\[0\]\[1\]: region 5 is not in regions"):
        SemanticMap(provenance=prov, nodes=m.nodes, regions=m.regions, region_edges=[(0, 5)], particles=ps)
