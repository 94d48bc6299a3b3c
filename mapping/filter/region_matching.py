"""Scan matches of one region's cloud against another's, cached and shared by all particles (part of
:mod:`mapping.filter.shared_evidence`): the check of a proposed region edge (step 1b,
:mod:`mapping.filter.closures`) and of a merge (step 1c, :mod:`mapping.filter.merge`).

A region's cloud is the scans of its ``region_scan_nodes`` nodes nearest its mean node (or an anchor node), in
that node's frame, voxel-thinned. A match is keyed by the two node sets, the two frame nodes, the initial guess
rounded to 0.2 m / 0.05 rad and the search window, so particles that agree on a region pair share it.

The scans are posed by the particle's estimate (the paper), or, with ``region_match.chain_cloud``, by the
registered odometry chain (:func:`chain_relative`): each run of consecutive cloud nodes is composed from the
consecutive scan-match edges of one anchor node, and only the anchor's place relative to the frame node is the
particle's. Over a few metres of path the chain is consistent to centimetres, while a particle's estimate after a
wrong or near-right closure is bent, and a bent cloud bends every later match against it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mapping.config import SemmapConfig
from mapping.filter.lru import Lru
from mapping.filter.match_workers import MatchJob, MatchVerdict, resolve_workers, run_job, run_round
from mapping.filter.node_store import NodeStore
from mapping.filter.scan_matching import ScanMatchResult, prepare_reference
from mapping.filter.weights import subsample
from mapping.geometry import between, compose, inverse, transform_points

FloatArray = NDArray[np.float64]
_MATCH_POINTS = 300  # points of a region cloud used to search a region match


@dataclass(frozen=True)
class RegionMatch:
    """A scan match of region R_i's cloud (frame of its mean node ``cur_node``) to R_j's (``ref_node``)."""

    ref_node: int
    cur_node: int
    result: ScanMatchResult
    ref_cloud: FloatArray
    cur_cloud: FloatArray
    weak_direction: FloatArray | None = None  # unit (x, y) the match cannot fix (a corridor's axis), or None


@dataclass(frozen=True)
class MatchRequest:
    """One region match a particle asks for (arguments of :meth:`RegionMatcher.match_regions`)."""

    cur: list[int]
    ref: list[int]
    est: FloatArray
    window: tuple[float, float] | None = None
    ref_anchor: int | None = None
    cur_anchor: int | None = None


@dataclass(frozen=True)
class _MatchPlan:
    key: tuple[object, ...]
    cur_node: int
    cur_use: list[int]
    ref_node: int
    ref_use: list[int]
    guess: FloatArray
    xy: float
    th: float
    est: FloatArray


def voxel_downsample(points: FloatArray, size: float) -> FloatArray:
    """One point (the first) per ``size`` square cell, order kept."""
    if len(points) == 0:
        return points
    cells = np.floor(points / size).astype(np.int64)
    _, idx = np.unique(cells, axis=0, return_index=True)
    return points[np.sort(idx)]


def chain_poses(store: NodeStore, anchor: int, lo: int, hi: int) -> FloatArray:
    """Poses of nodes ``lo`` .. ``hi`` (``lo <= anchor <= hi``) in ``anchor``'s frame, composed along the registered
    consecutive edges (:meth:`~mapping.filter.node_store.NodeStore.odometry_edge`): forwards from the anchor, and
    backwards by the inverted edges."""
    rel = np.zeros((hi - lo + 1, 3))
    a = anchor - lo
    for i in range(a + 1, len(rel)):
        rel[i] = compose(rel[i - 1], store.odometry_edge(lo + i)[0])
    for i in range(a - 1, -1, -1):  # node i+1 in node i's frame, inverted
        rel[i] = compose(rel[i + 1], inverse(store.odometry_edge(lo + i + 1)[0]))
    return rel


def chain_runs(nodes: list[int], gap: int) -> list[list[int]]:
    """``nodes`` sorted and split where more than ``gap`` node indices lie between two of them."""
    runs: list[list[int]] = []
    for n in sorted(nodes):
        if runs and n - runs[-1][-1] <= gap + 1:
            runs[-1].append(n)
        else:
            runs.append([n])
    return runs


def chain_relative(store: NodeStore, frame: int, use: list[int], est: FloatArray, gap: int) -> FloatArray:
    """Poses of nodes ``use`` in node ``frame``'s frame from the odometry chain (``region_match.chain_cloud``).

    Each run of ``use`` (:func:`chain_runs`) is composed along the chain from one anchor: ``frame`` for its own run,
    the run's middle node for another (a revisit of the region), placed by the particle's estimate ``est``. The
    cloud's shape within a run is the chain's; only the runs' placement is the particle's."""
    at = {n: i for i, n in enumerate(use)}
    rel = np.zeros((len(use), 3))
    for run in chain_runs(use, gap):
        anchor = frame if frame in run else run[len(run) // 2]
        place = np.zeros(3) if anchor == frame else between(est[frame], est[anchor])
        poses = chain_poses(store, anchor, run[0], run[-1])
        for n in run:
            rel[at[n]] = compose(place, poses[n - run[0]])
    return rel


class RegionMatcher:
    """Region clouds, their prepared references and the region matches, cached in bounded LRUs."""

    def __init__(self, config: SemmapConfig, store: NodeStore) -> None:
        self.config = config
        self.store = store
        self._matches = Lru(512)
        self._clouds = Lru(256)
        self._references = Lru(16)

    def _cloud_nodes(self, members: list[int], est: FloatArray, anchor: int | None) -> tuple[int, list[int]]:
        """A region cloud's frame node (the region's mean node, or ``anchor``, one of its nodes) and the
        ``region_scan_nodes`` members nearest it, whose scans form the cloud (:meth:`_cloud`)."""
        xy = est[members, :2]
        centre = xy.mean(axis=0) if anchor is None else est[anchor, :2]
        order = np.argsort(((xy - centre) ** 2).sum(axis=1), kind="stable")
        return members[int(order[0])], [members[int(i)] for i in order[: self.config.region_match.scan_nodes]]

    def _cloud(self, mean: int, use: list[int], est: FloatArray) -> tuple[tuple[object, ...], FloatArray]:
        """The cloud of nodes ``use`` in ``mean``'s frame, and its key: particles whose estimates agree exactly on
        these relative poses (shared pose graphs) share the cloud and, in :meth:`match_regions`, its reference."""
        if not use:
            rel = np.zeros((0, 3))
        elif self.config.region_match.chain_cloud:
            rel = chain_relative(self.store, mean, use, est, self.config.region_match.chain_gap)
        else:
            rel = between(est[mean], est[use])
        key = (mean, tuple(use), rel.tobytes())
        cloud = self._clouds.get(key)
        if cloud is None:
            pts = [transform_points(r, self.store.nodes[n].points) for r, n in zip(rel, use)]
            cloud = voxel_downsample(np.vstack(pts), 0.05) if pts else np.zeros((0, 2))
            self._clouds.put(key, cloud)
        return key, cloud

    def match_regions(
        self,
        cur: list[int],
        ref: list[int],
        est: FloatArray,
        *,
        window: tuple[float, float] | None = None,
        ref_anchor: int | None = None,
        cur_anchor: int | None = None,
    ) -> RegionMatch:
        """Scan-match R_i (``cur``) to R_j (``ref``) from the particle's relative pose of their mean nodes.

        ``window`` is the correlative search half-width (metres, degrees), sized by the caller from the
        pose uncertainty; the verdict is :func:`mapping.filter.match_workers.judge`'s.
        """
        return self.match_regions_many([MatchRequest(cur, ref, est, window, ref_anchor, cur_anchor)])[0]

    def match_regions_many(self, requests: list[MatchRequest]) -> list[RegionMatch]:
        """The matches of one proposal round, as :meth:`match_regions` one after another would return them.

        The round's cache misses run side by side (:mod:`mapping.filter.match_workers`); the cache is then read and
        written in request order exactly as one request at a time would, so the results do not depend on the
        number of workers (a key seen earlier in the round, or evicted by a result of the round, is handled as
        the sequential order would)."""
        plans = [self._plan(r) for r in requests]
        todo: dict[tuple[object, ...], _MatchPlan] = {}
        for plan in plans:
            if plan.key not in self._matches and plan.key not in todo:
                todo[plan.key] = plan
        jobs = {key: self._job(plan) for key, plan in todo.items()}
        workers = resolve_workers(self.config.region_match.workers)
        found = run_round(list(jobs.values()), self._run_local, workers=workers, prepared_here=self._prepared)
        computed = dict(zip(jobs, found))
        out = []
        for plan in plans:
            match = self._matches.get(plan.key)
            if match is None:
                job = jobs.get(plan.key) or self._job(plan)  # not in the round: evicted by one of its results
                result, weak = computed[plan.key] if plan.key in computed else self._run_local(job)
                match = RegionMatch(
                    ref_node=plan.ref_node, cur_node=plan.cur_node, result=result, ref_cloud=job.reference_cloud,
                    cur_cloud=job.current_cloud, weak_direction=weak,
                )
                self._matches.put(plan.key, match)
            out.append(match)
        return out

    def _plan(self, r: MatchRequest) -> _MatchPlan:
        cur_node, cur_use = self._cloud_nodes(r.cur, r.est, r.cur_anchor)
        ref_node, ref_use = self._cloud_nodes(r.ref, r.est, r.ref_anchor)
        guess = between(r.est[ref_node], r.est[cur_node])
        sm = self.config.scan_match
        xy, th = r.window or (sm.search_window_xy, sm.search_window_theta_deg)
        bucket = tuple(np.round(guess / np.array([0.2, 0.2, 0.05])).astype(int).tolist())
        key = (tuple(r.cur), tuple(r.ref), cur_node, ref_node, bucket, round(xy, 1), round(th))
        return _MatchPlan(key, cur_node, cur_use, ref_node, ref_use, guess, xy, th, r.est)

    def _job(self, plan: _MatchPlan) -> MatchJob:
        """The plan's search: the current cloud thinned (the search cost is linear in its points), the
        reference at full density (what the likelihood field and normals need)."""
        _, cur_cloud = self._cloud(plan.cur_node, plan.cur_use, plan.est)
        ref_key, ref_cloud = self._cloud(plan.ref_node, plan.ref_use, plan.est)
        sm = self.config.scan_match
        cfg = sm.model_copy(
            update={
                "min_fitness": 0.0, "correlative": "always", "search_window_xy": plan.xy,
                "search_window_theta_deg": plan.th, "search_step_theta_deg": 2.0 if plan.th <= 40.0 else 3.0,
                "search_resolution": 0.05 if plan.xy <= 1.5 else 0.1,
            }
        )
        verdict = MatchVerdict(
            inlier_distance=sm.inlier_distance, min_conditioning=sm.min_conditioning,
            accept_degenerate=self.config.region_match.accept_degenerate,
            region_match_fitness=self.config.region_match.fitness,
        )
        probe = subsample(voxel_downsample(cur_cloud, 0.1), _MATCH_POINTS)
        return MatchJob(ref_cloud, probe, plan.guess, cfg, verdict, reference_key=ref_key, current_cloud=cur_cloud)

    def _prepared(self, job: MatchJob) -> bool:
        return (job.reference_key, job.config.search_resolution) in self._references

    def _run_local(self, job: MatchJob) -> tuple[ScanMatchResult, FloatArray | None]:
        key = (job.reference_key, job.config.search_resolution)
        reference = self._references.get(key)
        if reference is None:  # KD-tree, normals and (built on first use) likelihood field of this cloud
            reference = prepare_reference(job.reference_cloud, config=job.config)
            self._references.put(key, reference)
        return run_job(job, reference)
