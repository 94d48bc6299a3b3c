"""Evidence every particle shares: node scans, registered odometry, overlap values, cached matches.

Particles differ in topology and in their pose graphs, but much of the per-node work depends
only on the data: a node's scan and KD-tree, the scan match of consecutive nodes, the bisection
of a given node set, a region match from a given initial guess. Computing these once and
sharing them keeps the cost of N particles far below N times the cost of one.

Approximation (documented in docs/semantic-graph.md): a laser-overlap value between two nodes
is computed once, with the poses of the first particle that asks, and reused by all. Overlap
only depends on the two nodes' relative pose, which particles agree on for nodes of one region.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from mapping.config import SemmapConfig
from mapping.geometry import between, inverse, transform_points, wrap_angle
from mapping.filter.covisibility import NodeView, covisibility
from mapping.filter.laser_overlap import NodeScan, directed_overlap
from mapping.filter.nodes import Node, PosedScan
from mapping.filter.weights import scan_log_likelihood, subsample
from mapping.filter.pose_graph import odometry_sigmas
from mapping.filter.regions import Bisection, bisect
from mapping.sensed_area import SensedArea, area_overlap, build_sensed_area
from mapping.filter.match_workers import MatchJob, MatchVerdict, resolve_workers, run_job, run_round
from mapping.filter.scan_matching import ReferenceScan, ScanMatchResult, match_scans, prepare_reference

FloatArray = NDArray[np.float64]
_MATCH_POINTS = 300  # points of a region cloud used to search a region match
_REGISTER_POINTS = 90  # points of a scan registered to its node's scan


class _Lru(OrderedDict):
    def __init__(self, size: int) -> None:
        super().__init__()
        self.size = size

    def put(self, key: object, value: object) -> None:
        self[key] = value
        self.move_to_end(key)
        while len(self) > self.size:
            self.popitem(last=False)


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
    """One region match a particle asks for (arguments of :meth:`SharedEvidence.match_regions`)."""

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


class SharedEvidence:
    """Per-node data and caches shared by all particles of one mapper."""

    def __init__(self, config: SemmapConfig) -> None:
        self.config = config
        self.nodes: list[Node] = []
        self.scans: list[NodeScan] = []
        self._refs: dict[int, ReferenceScan] = {}
        self._odometry: list[tuple[FloatArray, FloatArray]] = []  # node k: (relative pose from k-1, sigmas)
        self._overlap: dict[tuple[int, int], float] = {}
        self._views: dict[int, list[tuple[FloatArray, FloatArray, FloatArray]]] = {}
        self._areas: dict[int, SensedArea] = {}
        self._node_views: dict[int, NodeView] = {}
        self._bisections = _Lru(512)
        self._matches = _Lru(512)
        self._clouds = _Lru(256)
        self._references = _Lru(16)
        self._likelihoods = _Lru(256)
        # Per-scan registration to its node, for the trajectory export.
        self.scan_t: list[float] = []
        self.scan_node: list[int] = []
        self.scan_rel: list[FloatArray] = []
        self.scan_registered: list[bool] = []
        self._scan_points: list[FloatArray | None] = []
        self._registered_upto = 0

    # -- nodes and odometry edges ------------------------------------------------------------
    def add_node(self, node: Node) -> None:
        self.nodes.append(node)
        self.scans.append(NodeScan(node.points))
        if node.id == 0:
            self._odometry.append((np.zeros(3), np.zeros(3)))
            return
        prev = self.nodes[node.id - 1]
        guess = between(prev.odom, node.odom)
        rel, sigmas = guess, odometry_sigmas(guess, config=self.config.pose_graph)
        if self.config.topology.register_consecutive:
            res = self._register(prev.id, node.points, guess, max_shift=0.5, max_turn=0.25)
            if res is not None:
                rel = res.pose
                cov = np.linalg.pinv(res.information)
                pg = self.config.pose_graph
                floor = np.array([pg.odom_trans_floor, pg.odom_trans_floor, pg.odom_rot_floor])
                sigmas = np.sqrt(np.clip(np.diag(cov), 0.0, None)) + floor
        self._odometry.append((rel, sigmas))

    def odometry_edge(self, k: int) -> tuple[FloatArray, FloatArray]:
        """Relative pose of node ``k`` in node ``k-1``'s frame and its sigmas."""
        return self._odometry[k]

    def reference(self, node: int) -> ReferenceScan:
        ref = self._refs.get(node)
        if ref is None:
            ref = prepare_reference(self.nodes[node].points, config=self.config.scan_match)
            self._refs[node] = ref
        return ref

    def _register(
        self, node: int, points: FloatArray, guess: FloatArray, *, max_shift: float, max_turn: float
    ) -> ScanMatchResult | None:
        """ICP of ``points`` to node ``node``'s scan; ``None`` unless converged close to the odometry guess."""
        if len(points) < self.config.scan_match.min_points or len(self.nodes[node].points) < 3:
            return None
        cfg = self.config.scan_match.model_copy(update={"correlative": "off"})
        # Consecutive scans start from an odometry guess good to centimetres: a thinned scan suffices.
        res = match_scans(self.reference(node), subsample(points, _REGISTER_POINTS), initial=guess, config=cfg)
        if not res.converged:
            return None
        d = res.pose - guess
        if np.hypot(d[0], d[1]) > max_shift or abs(float(wrap_angle(d[2]))) > max_turn:
            return None
        return res

    def add_posed_scan(self, posed: PosedScan) -> None:
        """Keep a scan for the trajectory export; it is registered to its node's scan only when asked
        (:meth:`scan_relatives`), so the cost is paid once per export, not on the mapping path."""
        node = self.nodes[posed.node]
        guess = between(node.odom, posed.odom)
        if self.config.bisection.similarity == "area":
            self._views.setdefault(posed.node, []).append((guess, posed.laser_origin, posed.points))
        own = posed.t == node.t
        self.scan_t.append(posed.t)
        self.scan_node.append(posed.node)
        self.scan_rel.append(np.zeros(3) if own else guess)
        self.scan_registered.append(own)
        self._scan_points.append(None if own else posed.points)

    def scan_relatives(self) -> FloatArray:
        """``(n_scans, 3)``: each scan's pose in its node's frame, registered by ICP where it converges
        (odometry otherwise; ``scan_registered`` says which). Computed once per scan and kept."""
        if self.config.topology.register_scans:
            for i in range(self._registered_upto, len(self.scan_t)):
                pts = self._scan_points[i]
                if pts is None:
                    continue
                res = self._register(self.scan_node[i], pts, self.scan_rel[i], max_shift=0.3, max_turn=0.15)
                if res is not None:
                    self.scan_rel[i] = res.pose
                    self.scan_registered[i] = True
                self._scan_points[i] = None
            self._registered_upto = len(self.scan_t)
        return np.asarray(self.scan_rel).reshape(-1, 3)

    # -- region creation (eq. 6) ---------------------------------------------------------
    def overlap(self, i: int, j: int, est: FloatArray) -> float:
        key = (i, j) if i < j else (j, i)
        v = self._overlap.get(key)
        if v is None:
            r = self.config.bisection.overlap_radius
            a, b = self.scans[i], self.scans[j]
            kind = self.config.bisection.similarity
            if kind in ("visibility", "mixed"):
                cfg = self.config.bisection
                v = covisibility(
                    self.view(i), est[i], self.view(j), est[j], margin=cfg.visibility_margin,
                    min_aperture=cfg.visibility_aperture,
                )
                if kind == "mixed":
                    v = 0.5 * v + 0.25 * (
                        directed_overlap(a, est[i], b, est[j], radius=r) + directed_overlap(b, est[j], a, est[i], radius=r)
                    )
            elif kind == "area":
                v = area_overlap(self.sensed_area(i), est[i], self.sensed_area(j), est[j])
                if max(i, j) == len(self.nodes) - 1:
                    return v  # the newest node's area still grows with its next scans: not cached
            else:
                v = 0.5 * (
                    directed_overlap(a, est[i], b, est[j], radius=r) + directed_overlap(b, est[j], a, est[i], radius=r)
                )
            self._overlap[key] = v
        return v

    def view(self, node: int) -> NodeView:
        """The node's beams for the co-visibility test (built once)."""
        v = self._node_views.get(node)
        if v is None:
            v = NodeView(self.nodes[node].scan, open_range=self.config.bisection.visibility_open_range)
            self._node_views[node] = v
        return v

    def sensed_area(self, node: int) -> SensedArea:
        """Free space sensed by the node's scans (final once the next node exists)."""
        area = self._areas.get(node)
        if area is None:
            cfg = self.config.bisection
            area = build_sensed_area(self._views[node], resolution=cfg.area_resolution, max_range=cfg.area_max_range)
            if node < len(self.nodes) - 1:
                self._areas[node] = area
                del self._views[node]
        return area

    def bisection(self, members: tuple[int, ...], est: FloatArray) -> Bisection:
        cut = self._bisections.get(members)
        if cut is None:
            k = len(members)
            w = np.eye(k)
            for a in range(k):
                for b in range(a + 1, k):
                    w[a, b] = w[b, a] = self.overlap(members[a], members[b], est)
            cut = bisect(w)
            self._bisections.put(members, cut)
        return cut

    # -- region edges and merges (§IV-A.2-3) ------------------------------------------------
    def _cloud_nodes(self, members: list[int], est: FloatArray, anchor: int | None) -> tuple[int, list[int]]:
        """A region cloud's frame node (the region's mean node, or ``anchor``, one of its nodes) and the
        ``region_scan_nodes`` members nearest it, whose scans form the cloud (:meth:`_cloud`)."""
        xy = est[members, :2]
        centre = xy.mean(axis=0) if anchor is None else est[anchor, :2]
        order = np.argsort(((xy - centre) ** 2).sum(axis=1), kind="stable")
        return members[int(order[0])], [members[int(i)] for i in order[: self.config.topology.region_scan_nodes]]

    def _cloud(self, mean: int, use: list[int], est: FloatArray) -> tuple[tuple[object, ...], FloatArray]:
        """The cloud of nodes ``use`` in ``mean``'s frame, and its key: particles whose estimates agree exactly on
        these relative poses (shared pose graphs) share the cloud and, in :meth:`match_regions`, its reference."""
        rel = between(est[mean], est[use]) if use else np.zeros((0, 3))
        key = (mean, tuple(use), rel.tobytes())
        cloud = self._clouds.get(key)
        if cloud is None:
            pts = [transform_points(r, self.nodes[n].points) for r, n in zip(rel, use)]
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
        workers = resolve_workers(self.config.topology.match_workers)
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
            accept_degenerate=self.config.topology.accept_degenerate,
            region_match_fitness=self.config.topology.region_match_fitness,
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

    def explains(self, match: RegionMatch, n_cur: int, n_ref: int, *, share: float | None = None) -> bool:
        """Merge test: a ``share`` (default ``merge_overlap``) of the smaller region's points lies within
        ``merge_radius`` of the larger's after alignment."""
        cfg = self.config.topology
        if n_cur <= n_ref:
            small = transform_points(match.result.pose, match.cur_cloud)
            large = match.ref_cloud
        else:
            small = transform_points(inverse(match.result.pose), match.ref_cloud)
            large = match.cur_cloud
        if len(small) == 0 or len(large) == 0:
            return False
        d, _ = cKDTree(large).query(small, distance_upper_bound=cfg.merge_radius)
        return float(np.isfinite(d).mean()) >= (cfg.merge_overlap if share is None else share)

    # -- weights (§IV-D) ---------------------------------------------------------------------
    def scan_log_likelihood(self, k: int, est: FloatArray) -> float:
        """Likelihood of node ``k``'s scan at its estimate against nearby earlier nodes (not the newest)."""
        cfg = self.config.weights
        last = k - cfg.exclude_recent
        if last <= 0:
            return 0.0
        d = np.hypot(*(est[:last, :2] - est[k, :2]).T)
        near = np.flatnonzero(d <= cfg.map_radius)
        if near.size == 0:
            return 0.0
        near = near[np.argsort(d[near], kind="stable")[: cfg.map_nodes]]
        key = (k, tuple(near.tolist()), np.round(est[near], 3).tobytes(), np.round(est[k], 3).tobytes())
        v = self._likelihoods.get(key)
        if v is None:
            world = np.vstack([transform_points(est[n], self.nodes[n].points) for n in near])
            v = scan_log_likelihood(self.nodes[k].points, est[k], world, config=cfg)
            self._likelihoods.put(key, v)
        return float(v)
