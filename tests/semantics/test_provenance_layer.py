"""The removal provenance uses (issue 20 item 3): ``FactorGraphSemantics.without_appearance`` gives the marginals of a
layer that never saw that classifier output, place labels included."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.semantics.factor_graph import FactorGraphSemantics

# (node, source, class weights by position); node 2 is observed twice by the laser (one summed factor).
OUTPUTS = [(0, "laser", [0.7, 0.2, 0.1]), (1, "camera", [0.1, 0.8, 0.1]), (1, "laser", [0.3, 0.3, 0.4]),
           (2, "laser", [0.2, 0.5, 0.3]), (2, "laser", [0.6, 0.2, 0.2]), (3, "camera", [0.5, 0.25, 0.25])]  # fmt: skip


def _layer(skip: tuple[int, str] | None, tau: float) -> FactorGraphSemantics:
    layer = FactorGraphSemantics(appearance_correlation=tau)
    classes = layer.appearance_classes
    for n in range(4):
        layer.add_node(n, 0 if n < 3 else 1)
    for n, source, w in OUTPUTS:
        if (n, source) != skip:
            layer.observe_appearance(n, source, {c: v for c, v in zip(classes, w)})
    layer.observe_place_label(1, "kitchen", 0.8, key="utterance:0")
    layer.observe_label(2, "office", 0.5, key="utterance:1")
    return layer


@pytest.mark.parametrize("tau", [0.0, 0.6])
@pytest.mark.parametrize("skip", [(0, "laser"), (1, "camera"), (1, "laser"), (2, "laser"), (3, "camera")])
def test_without_an_output_is_never_having_seen_it(skip: tuple[int, str], tau: float) -> None:
    full = _layer(None, tau)
    assert (skip[0], skip[1], False) in full.appearance_outputs(0 if skip[0] < 3 else 1)
    gone = full.without_appearance(skip[0], skip[1], False)
    never = _layer(skip, tau)
    for r in (0, 1):
        np.testing.assert_allclose(gone.category_distribution(r), never.category_distribution(r), rtol=0, atol=1e-12)
        np.testing.assert_allclose(gone.label_distribution(r), never.label_distribution(r), rtol=0, atol=1e-12)
    r = 0 if skip[0] < 3 else 1
    assert np.abs(gone.category_distribution(r) - full.category_distribution(r)).max() > 1e-6  # it did matter
    assert (skip[0], skip[1], False) not in gone.appearance_outputs(0 if skip[0] < 3 else 1)
    # The layer it was taken from is untouched.
    np.testing.assert_array_equal(full.category_distribution(0), _layer(None, tau).category_distribution(0))
    with pytest.raises(KeyError, match=f"node {skip[0]} has no external {skip[1]} output"):
        gone.without_appearance(skip[0], skip[1], False)
