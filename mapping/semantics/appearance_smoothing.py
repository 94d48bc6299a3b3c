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

The layer factory (``mapping.semantics.builtin.semantic_layer_factory``) applies :func:`smoothed_model` to the
configured model, so a smoothed layer has every other ``semantics.*`` option as well.
"""

from __future__ import annotations

from mapping.semantics.model import SemanticModel


def smoothed_model(model: SemanticModel, epsilon: float) -> SemanticModel:
    """``model`` with every row of ``category_appearance`` mixed with the uniform one: (1 − ε) P + ε / A."""
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"appearance_smoothing: must be in [0, 1], got {epsilon}")
    floor = epsilon / len(model.appearance_classes)
    table = {c: {a: (1.0 - epsilon) * p + floor for a, p in row.items()}
             for c, row in model.category_appearance.items()}
    return model.with_tables(category_appearance=table)

