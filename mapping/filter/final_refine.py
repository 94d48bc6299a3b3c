"""A final local refinement of the exported particle's pose graph (``pose_graph.finish_local_radius``, issue 18).

At the end of the stream every node of the ML particle is scan matched, by ICP from its final estimate, to its
``finish_local_pairs`` nearest earlier nodes (two or more back, within ``finish_local_radius`` at the estimate);
each match that converges within ``finish_local_max_shift_m`` / ``finish_local_max_turn_deg`` of where the estimate
puts it becomes a constraint (a ``"local"`` factor record, not a region edge) at ``finish_local_sigma_xy`` / ``finish_local_sigma_theta_deg``, with the graph's
Huber kernel. The whole graph is then solved by Levenberg-Marquardt from the estimate, and the particle's iSAM2
graph rebuilt at that solution.

Beyond the paper, whose constraints are region edges only: the filter links two regions by one region match, so
a revisit is held by a few constraints and the nodes between them follow the chain; on the real logs the
relations 100 s or more apart then carry most of the remaining error (Intel 0.054 of 0.072 m, MIT CSAIL 0.023 of
0.060, benchmarks/results/notes/issue18-loops.md). Once the filter has closed the loops, the estimate is within
centimetres of every revisited node, so small ICP matches from it (as Karto's and slam_toolbox's links to nearby
chains, and Cartographer's final optimisation) tie the two passes together node by node. It runs once, on the
exported particle only (the others are not exported); the topology and the weights are unchanged.
"""

from __future__ import annotations

import math

import gtsam
import numpy as np
from numpy.typing import NDArray

from mapping.config import SemmapConfig
from mapping.filter.metric import refresh_estimates
from mapping.filter.node_store import NodeStore
from mapping.filter.particle import Particle
from mapping.filter.pose_graph import FactorRecord, PoseGraph, gtsam_factor
from mapping.filter.scan_matching import ReferenceScan, match_scans, prepare_reference
from mapping.filter.weights import subsample
from mapping.geometry import between, wrap_angle

FloatArray = NDArray[np.float64]
_POINTS = 90  # points of a node's scan matched to its neighbours (as the consecutive match)
_MIN_GAP = 2  # a node is matched to nodes at least this many back (the previous one is its own edge)


def local_matches(est: FloatArray, store: NodeStore, config: SemmapConfig) -> list[FactorRecord]:
    """The constraints of the final refinement at the estimate ``est`` ``(n, 3)``: node ``k`` matched to its nearest
    earlier nodes (see the module docstring)."""
    pg = config.pose_graph
    assert pg.finish_local_radius is not None
    cfg = config.scan_match.model_copy(update={"correlative": "off"})
    points = [n.points for n in store.nodes]
    refs: dict[int, ReferenceScan] = {}
    info = np.diag(1.0 / np.square([pg.finish_local_sigma_xy, pg.finish_local_sigma_xy,
                                    math.radians(pg.finish_local_sigma_theta_deg)]))  # fmt: skip
    max_turn = math.radians(pg.finish_local_max_turn_deg)
    out: list[FactorRecord] = []
    for k in range(_MIN_GAP, len(est)):
        if len(points[k]) < cfg.min_points:
            continue
        dist = np.hypot(est[: k - _MIN_GAP + 1, 0] - est[k, 0], est[: k - _MIN_GAP + 1, 1] - est[k, 1])
        near = [int(j) for j in np.argsort(dist, kind="stable") if dist[j] <= pg.finish_local_radius]
        cur = subsample(points[k], _POINTS)
        for j in near[: pg.finish_local_pairs]:
            if len(points[j]) < 3:
                continue
            ref = refs.get(j)
            if ref is None:
                ref = refs[j] = prepare_reference(points[j], config=cfg)
            guess = between(est[j], est[k])
            res = match_scans(ref, cur, initial=guess, config=cfg)
            if not res.converged:
                continue
            d = between(guess, res.pose)
            if math.hypot(d[0], d[1]) > pg.finish_local_max_shift_m or abs(float(wrap_angle(d[2]))) > max_turn:
                continue
            out.append(FactorRecord("local", (j, k), res.pose.copy(), info, pg.constraint_huber))
    return out


def solve(factors: list[FactorRecord], initial: FloatArray) -> FloatArray:
    """``factors`` solved by Levenberg-Marquardt from ``initial`` ``(n, 3)``; ``(n, 3)`` poses in key order."""
    graph = gtsam.NonlinearFactorGraph()
    for rec in factors:
        graph.add(gtsam_factor(rec))
    values = gtsam.Values()
    for k, p in enumerate(initial):
        values.insert(k, gtsam.Pose2(float(p[0]), float(p[1]), float(p[2])))
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(100)
    result = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
    return np.asarray(gtsam.utilities.extractPose2(result), dtype=float).reshape(-1, 3)


def refine(p: Particle, store: NodeStore, config: SemmapConfig) -> int:
    """Add the final refinement's constraints to ``p``'s graph and re-solve it (a new graph: one shared with
    resampled copies is left as it was); returns how many were added."""
    refresh_estimates(p)
    if len(p.est) != len(store.nodes) or len(p.est) <= _MIN_GAP:
        return 0
    extra = local_matches(p.est, store, config)
    if not extra:
        return 0
    factors = list(p.poses.factors) + extra
    solution = solve(factors, p.est)
    p.poses = PoseGraph.rebuild(factors, dict(enumerate(solution)), config=p.poses.config)
    refresh_estimates(p)
    return len(extra)
