"""semantics.appearance_correlation_length (issue 19): with ρ, two nodes' classifier outputs are correlated by
ρ exp(−d / ℓ) of their distance, so a compact office misread as open area still yields to its heard "office" label
(as with one ρ for the region), while a region the segmentation made of six places keeps its many corridor looks
against two heard room words (one ρ for the region lets them flip it: lab_b_scan/1's region 1)."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import SemmapConfig
from mapping.semantics import FactorGraphSemantics
from mapping.semantics.appearance_decay import decayed_look_weights, effective_looks
from mapping.semantics.factor_graph import appearance_tempering

from layer_helpers import mapper_layer

OPEN = {"room": 0.05, "hallway": 0.05, "open_area": 0.9}
ROOM = {"room": 0.9, "hallway": 0.05, "open_area": 0.05}
HALL = {"room": 0.05, "hallway": 0.9, "open_area": 0.05}
Place = tuple[list[tuple[float, float]], list[dict[str, float]]]


def _grid(x0: float, y0: float, n: int, width: int = 3) -> list[tuple[float, float]]:
    return [(x0 + k % width, y0 + k // width) for k in range(n)]


def _line(x0: float, y0: float, n: int) -> list[tuple[float, float]]:
    return [(x0 + k, y0) for k in range(n)]


def _region(layer: FactorGraphSemantics, region: int, first: int, places: list[Place]) -> None:
    k = first
    for xy, looks in places:
        for (x, y), look in zip(xy, looks, strict=True):
            layer.observe_position(k, x, y)
            layer.add_node(k, region)
            layer.observe_appearance(k, "laser", look)
            k += 1


#: lab_b_scan/1's region 1 in small: two corridors, a lobby, a conference room, a lounge and two offices in one
#: region (57 nodes; looks 35 hallway / 18 room / 4 open area), metres apart.
SIX_PLACES: list[Place] = [
    (_line(0, 0, 5), [HALL] * 5), (_grid(8, 0, 24, 5), [HALL] * 18 + [ROOM] * 6), (_line(15, 0, 4), [HALL] * 4),
    (_grid(22, 0, 8), [ROOM] * 4 + [HALL] * 2 + [OPEN] * 2), (_grid(22, 8, 8), [ROOM] * 4 + [HALL] * 2 + [OPEN] * 2),
    (_grid(30, 0, 5), [ROOM] * 3 + [HALL] * 2), (_grid(30, 6, 3), [ROOM] + [HALL] * 2)]
#: office_g/0's region 15 in small: 11 nodes of one 3 × 4 m office read 7 open area / 2 room / 2 hallway.
OFFICE: list[Place] = [(_grid(0, 0, 11), [OPEN] * 7 + [ROOM] * 2 + [HALL] * 2)]


def test_distant_places_of_one_region_stay_independent_looks_and_one_room_does_not() -> None:
    paper = mapper_layer()
    region_wide = mapper_layer(appearance_region_correlation=0.25)
    decaying = mapper_layer(appearance_region_correlation=0.25, appearance_correlation_length=3.0)
    for layer in (paper, region_wide, decaying):
        _region(layer, 0, 0, OFFICE)
        layer.observe_label(0, "office", 0.8, key="utterance:0")
        _region(layer, 1, 100, SIX_PLACES)
        layer.observe_label(140, "study", 0.8, key="utterance:1")
        layer.observe_label(150, "meeting room", 0.8, key="utterance:2")
    cats = paper.categories
    top = {name: (cats[int(np.argmax(layer.category_distribution(0)))],
                  cats[int(np.argmax(layer.category_distribution(1)))])
           for name, layer in (("paper", paper), ("region-wide", region_wide), ("decaying", decaying))}
    assert top["paper"] == ("lab", "hallway")  # the paper: 11 looks outvote "office"
    assert top["region-wide"][0] == "office" and top["region-wide"][1] != "hallway"  # two words flip six places
    assert top["decaying"] == ("office", "hallway")
    hall = cats.index("hallway")
    assert decaying.category_distribution(1)[hall] > paper.category_distribution(1)[hall] - 0.02
    # the per-node appearance marginal uses the same weights (the others' weighted share)
    assert decaying.appearance_distribution(110).argmax() == paper.appearance_distribution(110).argmax()


def test_the_weights_reduce_to_the_region_wide_correlation_and_count_clusters() -> None:
    pos = np.array(_grid(0, 0, 11), dtype=float)
    far = decayed_look_weights(pos, 0.25, 1e9)
    assert far == pytest.approx(np.full(11, appearance_tempering(11, 0.25)))
    two_rooms = np.vstack([np.zeros((6, 2)), np.full((6, 2), 1e4)])  # two clusters of 6, 10 km apart
    assert effective_looks(two_rooms, 0.25, 3.0) == pytest.approx(2 * 6 / (1 + 5 * 0.25))
    unknown = np.full((4, 2), np.nan)
    assert decayed_look_weights(unknown, 0.25, 3.0) == pytest.approx(np.full(4, appearance_tempering(4, 0.25)))


def test_the_length_is_validated_and_needs_a_correlation() -> None:
    with pytest.raises(ValueError, match="needs appearance_region_correlation"):
        FactorGraphSemantics(appearance_correlation_length=3.0)
    with pytest.raises(ValueError, match="appearance_correlation_length"):
        SemmapConfig().with_overrides({"semantics.appearance_correlation_length": 0.0})
