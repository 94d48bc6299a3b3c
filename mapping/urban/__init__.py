"""Semantic communities of city drives (Urban paper, issue 7): entities, descriptors, similarity, communities."""

from __future__ import annotations

from mapping.urban.communities import Cancelled, Partition, best_partition, sweep_resolution
from mapping.urban.descriptors import SlotFeatures, descriptors
from mapping.urban.entities import Entity, extract_entities
from mapping.urban.evaluation import AreaAccuracy, chunking_floor, per_area_accuracy
from mapping.urban.pipeline import cluster_descriptors, run_communities
from mapping.urban.result import CommunityResult, communities_geojson
from mapping.urban.route import Route, read_route

__all__ = [
    "AreaAccuracy", "Cancelled", "CommunityResult", "Entity", "Partition", "Route", "SlotFeatures",
    "best_partition", "chunking_floor", "cluster_descriptors", "communities_geojson", "descriptors",
    "extract_entities", "per_area_accuracy", "read_route", "run_communities", "sweep_resolution",
]  # fmt: skip
