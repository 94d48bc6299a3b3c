"""The semantic model file: the shipped default loads; malformed tables are rejected naming the field."""

from __future__ import annotations

import json

import pytest

from mapping.errors import InputError
from mapping.semantics import default_semantic_model, load_semantic_model


def _write(tmp_path, data):
    p = tmp_path / "model.json"
    p.write_text(json.dumps(data))
    return p


def _default_data():
    m = default_semantic_model()
    data = json.loads(m.to_json())
    data.pop("vocabulary", None)
    data["categories"] = m.categories
    return data


def test_default_model_matches_vocabulary():
    m = default_semantic_model()
    assert m.category_names == ("conference_room", "elevator_lobby", "hallway", "lab", "lounge", "office")
    assert m.appearance_classes == ["room", "hallway", "open_area"]
    assert {"hall", "hallway", "corridor", "walkway"} <= set(m.categories["hallway"])
    assert m.label_index("Corridor") == m.label_names.index("corridor")


def test_round_trip(tmp_path):
    data = _default_data()
    m = load_semantic_model(_write(tmp_path, data))
    assert m.category_appearance == default_semantic_model().category_appearance
    assert load_semantic_model(_write(tmp_path, json.loads(m.to_json()))) == m


@pytest.mark.parametrize(
    ("edit", "field", "reason"),
    [
        (lambda d: d["category_appearance"].update(lab={"room": 0.9, "hallway": 0.5, "open_area": 0.2}),
         "category_appearance.lab", "row must sum to 1, sums to 1.6"),
        (lambda d: d["category_appearance"]["lab"].pop("room"), "category_appearance.lab.room", "missing entry"),
        (lambda d: d["category_appearance"].pop("office"), "category_appearance.office", "missing row"),
        (lambda d: d["confusion"]["laser"]["room"].update(room=-0.1, hallway=1.0), "confusion.laser.room.room",
         "must be a finite probability >= 0, got -0.1"),
        (lambda d: d["confusion"]["laser"].update(kitchen={"room": 1.0}), "confusion.laser.kitchen",
         "unknown row 'kitchen'; rows are room, hallway, open_area"),
        (lambda d: d["confusion"].update(sonar=d["confusion"]["laser"]), "confusion.sonar",
         "unknown source; sources are laser, camera"),
        (lambda d: d["synonyms"].update(canteen="cafeteria"), "synonyms.canteen",
         "'cafeteria' is not a label of any category"),
        (lambda d: d.update(label_association=1.5), "label_association", "Input should be less than 1"),
    ],
)
def test_malformed_tables_are_rejected_naming_the_field(tmp_path, edit, field, reason):
    data = _default_data()
    edit(data)
    p = _write(tmp_path, data)
    with pytest.raises(InputError) as info:
        load_semantic_model(p)
    assert info.value.field == field
    assert info.value.reason == reason
    assert str(info.value) == f"{p}: {field}: {reason}"


def test_referenced_vocabulary_is_resolved_next_to_the_file(tmp_path):
    (tmp_path / "vocab.json").write_text(json.dumps({"categories": {"hallway": ["hall"], "office": ["office"]},
                                                     "appearance_classes": ["room", "hallway"]}))
    data = {"vocabulary": "vocab.json",
            "category_appearance": {"hallway": {"room": 0.1, "hallway": 0.9}, "office": {"room": 0.9, "hallway": 0.1}},
            "confusion": {}}
    m = load_semantic_model(_write(tmp_path, data))
    assert m.label_names == ("hall", "office")
    data["vocabulary"] = "missing.json"
    with pytest.raises(InputError, match="vocabulary: cannot read"):
        load_semantic_model(_write(tmp_path, data))


def test_yaml_model_file(tmp_path):
    yaml = pytest.importorskip("yaml")
    p = tmp_path / "model.yaml"
    p.write_text(yaml.safe_dump(_default_data()))
    assert load_semantic_model(p).category_appearance == default_semantic_model().category_appearance
