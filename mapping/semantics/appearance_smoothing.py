"""Additive smoothing of the category→appearance factor P(a | C) (issue 19; a deviation from ICRA 2014 §IV-C.1).

The paper uses the learned P(a | C) as it is. Ours is fit on simulated tours of generated floors
(``mapping/data/semantic_model.json``: EM over 3336 region samples), where an office never looks like an open
area: P(open_area | office) = 0.005 against 0.73 for a lab. The table's sampling error is small (718 office
samples), but its transfer error to other buildings is not: on the varied test bed's office_g the laser classifier
calls most office nodes open_area, and since a region's nodes share one appearance A_r (τ, docs/semantic-layer.md)
the region's appearance reaches C_r through that one factor, worth up to 0.73 / 0.005 ≈ 146× for lab, while an
egocentric "this room is the office" (ρ 0.8) is worth about 16× for office: the named room's label loses.

``semantics.appearance_smoothing`` ε mixes every row with the uniform distribution over the A appearance
classes, P'(a | C) = (1 − ε) P(a | C) + ε / A: the posterior mean of a symmetric Dirichlet prior on the row
(additive smoothing with pseudo-counts ε n_C / (A (1 − ε)) per class), read as "with probability ε the building's
category–appearance relation is not the training floors'". It bounds what one region's appearance can say about
its category by ((1 − ε) max + ε / A) / (ε / A) (ε = 0.15: ≈ 18×; office_g's open_area lab : office 0.67 / 0.054
≈ 12×, below the one label's 16×). ε = 0 is the paper's factor (off, the default).
"""

from __future__ import annotations

from collections.abc import Callable

from mapping.semantic_layer import SemanticLayer
from mapping.semantics.factor_graph import FactorGraphSemantics
from mapping.semantics.model import SemanticModel


def smoothed_model(model: SemanticModel, epsilon: float) -> SemanticModel:
    """``model`` with every row of ``category_appearance`` mixed with the uniform one: (1 − ε) P + ε / A."""
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"appearance_smoothing: must be in [0, 1], got {epsilon}")
    floor = epsilon / len(model.appearance_classes)
    table = {c: {a: (1.0 - epsilon) * p + floor for a, p in row.items()}
             for c, row in model.category_appearance.items()}
    return model.with_tables(category_appearance=table)


def smoothed_layer_factory(epsilon: float,
                           base: Callable[[], SemanticLayer]) -> Callable[[], SemanticLayer]:
    """``base`` (one layer per call) with its factor graph's P(a | C) smoothed by ε; ``base`` itself at ε = 0 or
    for a layer that is not a factor graph. The smoothed model is built once, so every particle shares one model
    object (label growth is memoised per model, and layers compare their model by identity)."""
    if epsilon == 0.0:
        return base
    proto = base()
    if not isinstance(proto, FactorGraphSemantics):
        return base
    model = smoothed_model(proto.model, epsilon)
    tau, outliers, ratio = proto.appearance_correlation, proto.appearance_outliers, proto.labelled_appearance_ratio
    rho, length = proto.appearance_region_correlation, proto.appearance_correlation_length
    return lambda: FactorGraphSemantics(model, appearance_correlation=tau, appearance_outliers=outliers,
                                        labelled_appearance_ratio=ratio, appearance_region_correlation=rho,
                                        appearance_correlation_length=length,
                                        labelled_hallway_looks=proto.labelled_hallway_looks)
