"""The semantic layer the mapper builds for its particles under given ``semantics.*`` settings (for the tests of
the layer's options: appearance smoothing, the labelled appearance bound, the category prior)."""

from __future__ import annotations

from mapping.config import ParticleConfig, SemmapConfig
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantics import FactorGraphSemantics


def mapper_layer(**semantics: object) -> FactorGraphSemantics:
    """The layer the mapper builds for its particles under these ``semantics.*`` settings."""
    cfg = SemmapConfig(particles=ParticleConfig(count=2)).with_overrides(
        {f"semantics.{k}": v for k, v in semantics.items()})
    layer = SemanticGraphMapper(cfg).particles[0].semantics
    assert isinstance(layer, FactorGraphSemantics)
    return layer
