"""The semantic layer (ICRA 2014 §IV-C): semantic model file, per-region factor graph, scene classifiers."""

from __future__ import annotations

from mapping.semantics.factor_graph import FactorGraphSemantics
from mapping.semantics.model import SemanticModel, default_semantic_model, load_semantic_model, parse_semantic_model

__all__ = [
    "FactorGraphSemantics",
    "SemanticModel",
    "default_semantic_model",
    "load_semantic_model",
    "parse_semantic_model",
]
