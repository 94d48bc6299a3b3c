"""semantics.region_extent_cue (issue 19): P(s_r | C_r) of a region's median scan extent as one more factor on C_r,
its ratios clipped below one heard label's; off by default (the paper's factor graph)."""

from __future__ import annotations

import numpy as np

from mapping.semantics.region_extent import load_region_extent_cue, scan_extent

from layer_helpers import mapper_layer

ROOM = {"room": 1.0, "hallway": 0.0, "open_area": 0.0}


def _room_region(extent: float, **semantics: object):  # type: ignore[no-untyped-def]
    layer = mapper_layer(**semantics)
    for n in range(12):
        layer.observe_builtin(n, "laser", ROOM)
        layer.observe_extent(n, extent)
        layer.add_node(n, 0)
    return layer


def test_scan_extent_is_the_clipped_fan_area_at_180_degrees() -> None:
    angles = np.linspace(-np.pi / 2, np.pi / 2, 181)
    inc = float(angles[1] - angles[0])
    assert scan_extent(np.full(181, 2.0), inc, 0.05, 8.0) == np.pi * 4.0 / 2.0 * np.sin(inc) / inc
    # no return (0, inf) counts as the clip; a 360° scan is scaled to 180°
    assert scan_extent(np.array([0.0, np.inf, 20.0]), inc, 0.05, 8.0) == scan_extent(np.full(3, 8.0), inc, 0.05, 8.0)
    assert scan_extent(np.full(361, 2.0), inc, 0.05, 8.0) == scan_extent(np.full(181, 2.0), inc, 0.05, 8.0)


def test_a_small_room_region_reads_office_first_with_the_cue_and_is_unchanged_without() -> None:
    off, on = _room_region(14.0), _room_region(14.0, region_extent_cue="builtin")
    cats = off.categories
    p_off, p_on = off.category_distribution(0), on.category_distribution(0)
    # Without the cue: the appearance cap (office, elevator lobby, conference room within 0.03 of each other).
    assert p_off[cats.index("office")] - p_off[cats.index("conference_room")] < 0.03
    # With it: office first by a clear margin over every other category.
    assert cats[int(np.argmax(p_on))] == "office"
    assert p_on[cats.index("office")] > 1.5 * np.sort(p_on)[-2]
    # A large room region tips away from office.
    big = _room_region(40.0, region_extent_cue="builtin").category_distribution(0)
    assert big[cats.index("office")] < p_off[cats.index("office")]


def test_the_cue_never_says_more_than_its_ratio_nor_outweighs_a_heard_label() -> None:
    cue = load_region_extent_cue("builtin")
    assert max(max(r) / min(r) for r in zip(*cue.table.values())) > 4.0  # the table alone would say more
    for extent in (5.0, 14.0, 18.0, 22.0, 40.0):
        on = _room_region(extent, region_extent_cue="builtin")
        off = _room_region(extent)
        ratio = on.category_distribution(0) / off.category_distribution(0)
        assert ratio.max() / ratio.min() <= 4.0 + 1e-9
        for word in ("office", "lounge", "lab", "conference room"):
            labelled, plain = _room_region(extent, region_extent_cue="builtin"), _room_region(extent)
            labelled.observe_label(3, word, 0.8, key="u")
            plain.observe_label(3, word, 0.8, key="u")
            p = labelled.category_distribution(0)
            assert labelled.categories[int(np.argmax(p))] == word.replace(" ", "_")
            np.testing.assert_allclose(p, plain.category_distribution(0))  # a heard label's region: no cue


def test_a_weak_label_keeps_the_cue_unless_the_label_ratio_is_one() -> None:
    weak = [_room_region(30.0, region_extent_cue="builtin"), _room_region(30.0),
            _room_region(30.0, region_extent_cue="builtin", region_extent_label_ratio=1.0)]
    for layer in weak:
        layer.observe_label(3, "office", 0.3, key="u")  # an allocentric clause's ρ: ≈ 4×, below the default 8×
    with_cue, plain, any_label = (layer.category_distribution(0) for layer in weak)
    assert not np.allclose(with_cue, plain)
    np.testing.assert_allclose(any_label, plain)
