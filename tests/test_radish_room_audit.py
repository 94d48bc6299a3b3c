"""benchmarks.mapping.radish_room_audit: the mapper's semantic layer on a given segmentation, and the hard
(most probable category) reading of a map."""

from __future__ import annotations

from benchmarks.mapping.radish_room_audit import hard, layered, with_prior
from benchmarks.mapping.radish_segmentation import DIGEST
from mapping.config import SemanticsConfig
from mapping.evaluation.semantic_metrics import cosine_to_one_hot
from mapping.semantic_map import SCHEMA, SemanticMap
from mapping.semantics import default_semantic_model

ROOM = {"room": 1.0, "hallway": 0.0, "open_area": 0.0}


def one_region_map(n: int) -> SemanticMap:
    cats = default_semantic_model().category_names
    return SemanticMap.model_validate({
        "schema": SCHEMA, "provenance": {"version": "test", "seed": 0, "particles": 1, "config": {}, "input": DIGEST},
        "nodes": [{"id": k, "t": float(k), "pose": [float(k), 0.0, 0.0], "region": 0} for k in range(n)],
        "regions": [{"id": 0, "nodes": list(range(n)), "category": {c: 1.0 / len(cats) for c in cats},
                     "labels": {"unknown": 1.0}}],
        "region_edges": [], "particles": [{"id": 0, "weight": 1.0, "log_weight": 0.0, "regions": 1}]})


def office(doc: SemanticMap) -> float:
    return cosine_to_one_hot(doc.regions[0].category, "office")


def test_the_mappers_layer_caps_a_room_region_where_the_fresh_layer_keeps_sharpening() -> None:
    # Fresh layer (τ = 0, radish_segmentation's independent-looks bracket): every 'room' reading multiplies office's lead.
    # Mapper's layer (τ 0.94, one shared appearance): the region's appearance is 'room' and the categories that
    # look like a room share it however many nodes agree.
    cfg = SemanticsConfig()
    fresh = [office(layered(one_region_map(n), [0] * n, set(), [ROOM] * n, None)) for n in (5, 40)]
    mapper = [office(layered(one_region_map(n), [0] * n, set(), [ROOM] * n, cfg)) for n in (5, 40)]
    assert fresh[1] > fresh[0] + 0.1
    assert abs(mapper[1] - mapper[0]) < 0.05
    assert mapper[1] < 0.6 < fresh[1]
    # A category prior that favours offices lifts the mapper's layer past the cap.
    model = default_semantic_model()
    prior = {c: (0.64 if c == "office" else 0.36 / (len(model.category_names) - 1)) for c in model.category_names}
    lifted = layered(one_region_map(40), [0] * 40, set(), [ROOM] * 40, cfg,
                     with_prior(model, prior))
    assert office(lifted) > 0.85


def test_hard_puts_all_of_each_regions_mass_on_its_most_probable_category() -> None:
    doc = layered(one_region_map(10), [0] * 10, set(), [ROOM] * 10, SemanticsConfig())
    top = max(doc.regions[0].category, key=doc.regions[0].category.get)  # type: ignore[arg-type]
    assert hard(doc).regions[0].category == {c: float(c == top) for c in doc.regions[0].category}
