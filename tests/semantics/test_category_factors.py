"""FactorGraphSemantics.category_factors (issue 19 cause (d) diagnostics): the factors it reads out are the ones the
belief is made of, and Fig. 4's own appearance factor is kept beside the tempered and clipped one."""

from __future__ import annotations

import numpy as np

from layer_helpers import mapper_layer

LASER_HALLWAY = {"room": 0.05, "hallway": 0.9, "open_area": 0.05}


def _softmax(v: np.ndarray) -> np.ndarray:
    p = np.exp(v - v.max())
    return p / p.sum()


def test_the_factors_multiply_to_the_belief_and_the_paper_factor_is_untempered() -> None:
    layer = mapper_layer(labelled_appearance_ratio=8.0, appearance_region_correlation=0.25)
    for n in range(9):
        layer.add_node(n, 0)
        layer.observe_appearance(n, "laser", LASER_HALLWAY)
    layer.observe_label(0, "lab", 0.8, key="utterance:0")
    f = layer.category_factors(0)
    assert f is not None
    total = f["prior"] + f["appearance"] + f["extent"] + f["label"]
    assert np.allclose(_softmax(total), layer.category_distribution(0), atol=1e-12)
    assert layer.appearance_looks(0) == 9 / (1 + 8 * 0.25)
    hall, lab = layer.categories.index("hallway"), layer.categories.index("lab")
    # nine corridor looks as independent (Fig. 4) say more for the hallway than the tempered three do
    paper = f["appearance_paper"][hall] - f["appearance_paper"][lab]
    used = f["appearance"][hall] - f["appearance"][lab]
    assert paper > used > 0.0
    assert f["label"][lab] - f["label"][hall] > 0.0
    plain = mapper_layer()
    plain.add_node(0, 0)
    plain.observe_appearance(0, "laser", LASER_HALLWAY)
    g = plain.category_factors(0)
    assert g is not None and np.array_equal(g["appearance"], g["appearance_paper"]) and not g["label"].any()


def test_labelled_hallway_looks_lets_a_heard_lab_win_in_a_room_read_as_a_corridor() -> None:
    """office_g's lab in small: nine nodes close together whose scans read "hallway", one heard "lab" (ρ 0.8). With
    the labelled bound alone the table's hallway ratio wins; with K the room's few looks leave the label to decide,
    while a corridor of many places (N_eff > K) keeps its hallway look against the same label."""
    opts = {"labelled_appearance_ratio": 8.0, "appearance_region_correlation": 0.25, "appearance_correlation_length": 5.0}
    cats = mapper_layer().categories
    for k, room_wins in ((None, False), (6.0, True)):
        layer = mapper_layer(**opts, **({} if k is None else {"labelled_hallway_looks": k}))
        for n in range(9):
            layer.add_node(n, 0)
            layer.observe_position(n, 0.5 * n, 0.0)
            layer.observe_appearance(n, "laser", LASER_HALLWAY)
        layer.observe_label(0, "lab", 0.8, key="utterance:0")
        assert (cats[int(np.argmax(layer.category_distribution(0)))] == "lab") is room_wins
    corridor = mapper_layer(**opts, labelled_hallway_looks=6.0)
    for n in range(40):
        corridor.add_node(n, 0)
        corridor.observe_position(n, 2.0 * n, 0.0)
        corridor.observe_appearance(n, "laser", LASER_HALLWAY)
    corridor.observe_label(0, "lab", 0.8, key="utterance:0")
    assert corridor.appearance_looks(0) > 6.0
    assert cats[int(np.argmax(corridor.category_distribution(0)))] == "hallway"
