"""Semantic communities of city drives (Urban paper, issue 7): entities, descriptors, similarity, communities.

The names below are imported on first use (PEP 562): a feature-extraction pool worker imports only
``mapping.urban.features`` and its few modules, not igraph and scipy (~0.4 s per worker start).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from mapping.urban.communities import Cancelled, Partition, best_partition, sweep_resolution
    from mapping.urban.descriptors import SlotFeatures, descriptors
    from mapping.urban.entities import Entity, extract_entities
    from mapping.urban.evaluation import AreaAccuracy, chunking_floor, per_area_accuracy
    from mapping.urban.pipeline import cluster_descriptors, run_communities
    from mapping.urban.result import CommunityResult, communities_geojson
    from mapping.urban.route import Route, read_route

_WHERE = {
    "communities": ("Cancelled", "Partition", "best_partition", "sweep_resolution"),
    "descriptors": ("SlotFeatures", "descriptors"),
    "entities": ("Entity", "extract_entities"),
    "evaluation": ("AreaAccuracy", "chunking_floor", "per_area_accuracy"),
    "pipeline": ("cluster_descriptors", "run_communities"),
    "result": ("CommunityResult", "communities_geojson"),
    "route": ("Route", "read_route"),
}
_MODULE_OF = {name: module for module, names in _WHERE.items() for name in names}

__all__ = sorted(_MODULE_OF)


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'mapping.urban' has no attribute {name!r}")
    return getattr(importlib.import_module(f"mapping.urban.{module}"), name)
