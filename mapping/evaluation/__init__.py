"""Evaluation: the metrics of ICRA 2014 §V on a semantic map, the relations metric of Kümmerle et al.
2009, and ATE/RPE of trajectories (definitions and choices: ``docs/metrics.md``)."""

from __future__ import annotations

from mapping.evaluation.association import Association, lookup_poses, node_pose_residuals
from mapping.evaluation.map_metrics import CategoryScores, MapMetrics, RegionScore, evaluate_map, evaluate_map_files
from mapping.evaluation.relations import (
    ErrorStats,
    Relations,
    RelationsError,
    read_relations,
    relations_error,
    relations_from_trajectory,
)
from mapping.evaluation.topology_metrics import TopologyScores, close_pairs, topology_scores
from mapping.evaluation.trajectory_error import TrajectoryError, align_se2, trajectory_error

__all__ = [
    "Association",
    "CategoryScores",
    "ErrorStats",
    "MapMetrics",
    "RegionScore",
    "Relations",
    "RelationsError",
    "TopologyScores",
    "TrajectoryError",
    "align_se2",
    "close_pairs",
    "evaluate_map",
    "evaluate_map_files",
    "lookup_poses",
    "node_pose_residuals",
    "read_relations",
    "relations_error",
    "relations_from_trajectory",
    "topology_scores",
    "trajectory_error",
]
