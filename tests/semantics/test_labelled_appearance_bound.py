"""semantics.labelled_appearance_ratio (issue 19): a region whose nodes all look like an open area cannot outvote
the room's own heard "office" label (ρ 0.8), while a region without such a label keeps the fitted appearance
factor bit for bit (the map without language is the paper's)."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import SemmapConfig
from mapping.semantics import FactorGraphSemantics

from layer_helpers import mapper_layer

LASER_OPEN_AREA = {"room": 0.05, "hallway": 0.05, "open_area": 0.9}
LASER_HALLWAY = {"room": 0.05, "hallway": 0.9, "open_area": 0.05}


def _open_region(layer: FactorGraphSemantics, region: int, nodes: range, label: tuple[str, float] | None,
                 look: dict[str, float] = LASER_OPEN_AREA) -> None:
    for n in nodes:
        layer.add_node(n, region)
        layer.observe_appearance(n, "laser", look)
    if label is not None:
        layer.observe_label(nodes[0], label[0], label[1], key=f"utterance:{region}")


def test_a_heard_office_label_wins_over_open_area_appearance() -> None:
    """office_g/0's region 15 in small: 11 open-area nodes and one "this room is the office"."""
    fitted, bounded = mapper_layer(), mapper_layer(labelled_appearance_ratio=8.0)
    for layer in (fitted, bounded):
        _open_region(layer, 0, range(11), ("office", 0.8))
    cats = fitted.categories
    office, lab = cats.index("office"), cats.index("lab")
    before, after = fitted.category_distribution(0), bounded.category_distribution(0)
    assert cats[int(np.argmax(before))] == "lab" and before[lab] > 5 * before[office]  # the table outvotes the label
    assert cats[int(np.argmax(after))] == "office" and after[office] > 1.5 * after[lab]


def test_regions_without_a_strong_label_keep_the_fitted_factor_bit_for_bit() -> None:
    fitted, bounded = mapper_layer(), mapper_layer(labelled_appearance_ratio=8.0)
    for layer in (fitted, bounded):
        _open_region(layer, 0, range(10), None)  # no label: a map without language
        _open_region(layer, 1, range(10, 20), ("office", 0.05))  # a weak (allocentric-like) label: < 8×
    for r in (0, 1):
        assert np.array_equal(fitted.category_distribution(r), bounded.category_distribution(r))
        assert np.array_equal(fitted.label_distribution(r), bounded.label_distribution(r))


def test_the_bound_is_validated() -> None:
    with pytest.raises(ValueError, match="labelled_appearance_ratio"):
        FactorGraphSemantics(labelled_appearance_ratio=1.0)
    with pytest.raises(ValueError, match="labelled_appearance_ratio"):
        SemmapConfig().with_overrides({"semantics.labelled_appearance_ratio": 0.5})


def test_a_room_label_leaked_into_a_corridor_region_does_not_flip_it() -> None:
    """The hallway's appearance ratios stay as fitted: a room's "office" landing on a corridor's region (the
    segmentation put the room's node there, or the lag picked it) leaves the corridor a hallway."""
    fitted, bounded = mapper_layer(), mapper_layer(labelled_appearance_ratio=8.0)
    for layer in (fitted, bounded):
        _open_region(layer, 0, range(12), ("office", 0.8), look=LASER_HALLWAY)
    hallway = fitted.categories.index("hallway")
    assert fitted.category_distribution(0)[hallway] > 0.8
    np.testing.assert_allclose(bounded.category_distribution(0), fitted.category_distribution(0), atol=1e-3)
