"""semantics.appearance_region_correlation (issue 19): the classifier outputs of one region's nodes count as
N_eff = N / (1 + (N − 1) ρ) looks, so a furnished office the laser misreads as open area on most of its nodes no
longer outvotes the room's own heard "office" label (ρ 0.8), a corridor stays a corridor, and a one-node region
keeps the paper's factor bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import SemmapConfig
from mapping.semantics import FactorGraphSemantics
from mapping.semantics.factor_graph import appearance_tempering

from layer_helpers import mapper_layer

OPEN = {"room": 0.05, "hallway": 0.05, "open_area": 0.9}
ROOM = {"room": 0.9, "hallway": 0.05, "open_area": 0.05}
HALL = {"room": 0.05, "hallway": 0.9, "open_area": 0.05}


def _region(layer: FactorGraphSemantics, region: int, first: int, looks: list[dict[str, float]]) -> None:
    for k, look in enumerate(looks):
        layer.add_node(first + k, region)
        layer.observe_appearance(first + k, "laser", look)


def test_a_heard_office_label_wins_over_a_region_misread_as_open_area() -> None:
    """office_g/0's region 15 in small: 11 nodes read 7 open area / 2 room / 2 hallway, one "this is the office"."""
    paper, tempered = mapper_layer(), mapper_layer(appearance_region_correlation=0.25)
    for layer in (paper, tempered):
        _region(layer, 0, 0, [OPEN] * 7 + [ROOM] * 2 + [HALL] * 2)
        layer.observe_label(0, "office", 0.8, key="utterance:0")
        _region(layer, 1, 100, [HALL] * 15)  # a corridor without a label
    cats = paper.categories
    before, after = paper.category_distribution(0), tempered.category_distribution(0)
    assert cats[int(np.argmax(before))] == "lab"  # the paper's product: 11 looks outvote the heard label
    assert cats[int(np.argmax(after))] == "office" and after[cats.index("office")] > 0.6
    hall = tempered.category_distribution(1)[cats.index("hallway")]
    assert hall > 0.85 and hall > paper.category_distribution(1)[cats.index("hallway")] - 0.03


def test_one_node_regions_and_the_option_off_are_the_papers_bit_for_bit() -> None:
    paper, tempered = mapper_layer(), mapper_layer(appearance_region_correlation=0.25)
    for layer in (paper, tempered):
        _region(layer, 0, 0, [OPEN])
        layer.observe_label(0, "office", 0.8, key="utterance:0")
    assert np.array_equal(paper.category_distribution(0), tempered.category_distribution(0))
    assert np.array_equal(paper.appearance_distribution(0), tempered.appearance_distribution(0))
    assert appearance_tempering(11, None) == 1.0 and appearance_tempering(1, 0.25) == 1.0
    assert appearance_tempering(11, 0.25) == pytest.approx(1.0 / 3.5)


def test_the_correlation_is_validated() -> None:
    with pytest.raises(ValueError, match="appearance_region_correlation"):
        FactorGraphSemantics(appearance_region_correlation=0.0)
    with pytest.raises(ValueError, match="appearance_region_correlation"):
        SemmapConfig().with_overrides({"semantics.appearance_region_correlation": 1.5})
