"""Per-node appearance marginals of the exported particle (the issue's "per node the appearance marginal on request")."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the mapper imports this package; import it only for type checking
    from mapping.semantic_graph import SemanticGraphMapper


def appearance_marginals(mapper: SemanticGraphMapper) -> dict[int, dict[str, float]]:
    """Node id → P(a_n = class | all evidence) in the ML particle; empty when its layer has no appearance variables."""
    sem = mapper.ml_particle().semantics
    marginal = sem.appearance_distribution
    if marginal is None:
        return {}
    classes = sem.appearance_classes  # type: ignore[attr-defined]
    return {n.id: {c: float(p) for c, p in zip(classes, marginal(n.id))} for n in mapper.nodes}
