"""Verification of a loop closure against local submaps, which refuses look-alikes (issue 18 item 2).

A region match (:mod:`mapping.filter.region_matching`) registers one region's cloud onto another's; two identical
offices or two cells of a corridor register just as well as the true place. Before such a match becomes a
pose-graph constraint (``closures.submap_fitness`` set) it must pass three tests, each against a *local
submap*: the scans of the ``closure_submap_nodes`` nodes either side of a node along the tour, posed by the
mapper's registered odometry chain (precise over a few metres, and the same for every particle, so one verdict
serves all of them):

* **score**: the current node's submap at the match pose has at least ``closure_submap_fitness`` of its points
  within the inlier distance of the reference node's submap. The submap reaches past the region (the corridor
  outside an office door, the approach to it), which is where look-alikes differ.
* **chain**: at least ``closure_chain_nodes`` consecutive nodes around the current node, each scan on its own at
  the pose the closure implies for it, reach that score too (slam_toolbox's ``loop_match_minimum_chain_size``):
  one scan can fit a wrong place, a stretch of the walk rarely does.
* **ambiguity**: the correlative score of the current submap over the search window around the match pose
  (Olson's likelihood field), best within ``closure_ambiguity_radius`` of the match against best beyond it; when
  the second peak reaches ``closure_ambiguity_ratio`` of the first (another cell of a corridor, a repeated
  structure) the match is not accepted. Karto judges the same thing by the covariance of its correlative
  response; a ratio of peaks is the direct form of Lowe's test. Across places the same ratio applies between the
  converged matches of one proposal round (:func:`ambiguous_pairs`): a region that matches two different places
  nearly equally well closes to neither.
* **free-space conflict**: points of one submap where the other saw empty space. ``closures.conflict_mode`` "share"
  counts every such point (a share of the submap, of one scan); "runs" counts only what looks like a wall: the
  submap's scans vote per cell, as in a probability grid (Cartographer's: each scan updates a cell once, a hit
  before a miss), a cell is empty when at least ``closures.free_misses`` scans' beams crossed it and none hit it
  or a neighbour, and only a connected run of the other submap's points in such cells, ``closures.conflict_run``
  metres long, contradicts. People walking, glass, beams grazing a wall put isolated returns there; a corridor's
  end wall where the other pass saw the corridor go on is a run.

Deviations from the ICRA 2014 paper (docs/semantic-graph.md, "Closure verification against submaps"): the paper
accepts any converged region match. That is what joins identical rooms, and once joined nothing takes them
apart; these tests refuse the closure before it enters the graph.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from mapping.config import SemmapConfig
from mapping.filter.lru import Lru
from mapping.filter.node_store import NodeStore
from mapping.filter.region_matching import chain_poses, voxel_downsample
from mapping.filter.verification_memo import VerificationMemo, call_digest, submap_digest
from mapping.geometry import compose, inverse, transform_points

FloatArray = NDArray[np.float64]

_FIELD_RES = 0.05  # metres; cells of the ambiguity likelihood field
_FIELD_SIGMA = 0.1  # metres; its Gaussian width (the correlative search's)
_STEP_XY = 0.1  # metres; translation step of the ambiguity landscape
_STEP_TH = math.radians(2.5)  # rotation step of the ambiguity landscape
_HALF_TH = math.radians(10.0)  # rotation half-width of the ambiguity landscape
_PROBE = 250  # submap points scored per pose of the landscape
_FREE_RES = 0.1  # metres; cells of a submap's free space
_FREE_RAY_MAX = 8.0  # metres; beams mark free space up to this far
_FREE_END_GAP = 0.3  # metres; and stop this short of their return
_RUN_LINK = 0.25  # metres; contradicting points this close belong to one run


@dataclass(frozen=True)
class SubmapVerdict:
    """The submap tests of one closure: its score, the longest agreeing chain of nodes, the best and
    second-best correlative peaks and, when refused, why."""

    score: float
    chain: int
    peak: float
    second: float
    conflict: float
    node_conflict: float
    reason: str = ""
    run: float = 0.0  # metres; the longest contradicting run of either submap in the other's empty cells
    node_run: float = 0.0  # metres; the longest of one scan of the chain in the reference's empty cells
    turned: float = 0.0  # best landscape score of the current submap turned by 180° (place_recognition.turned_alternative_ratio)

    @property
    def accepted(self) -> bool:
        return not self.reason


class _Submap:
    """One local submap: its nodes, their poses ``rel`` (n, 3) in the centre node's frame and their scans, with its
    digest (:func:`~mapping.filter.verification_memo.submap_digest`). What is derived from them (the cloud, its
    KD-tree, the free-space grids, the thinned cloud, the probe points) is computed on first use: a call answered by
    the memo reads only the digest, the ambiguity landscape only the cloud, a verifier that measures no runs never
    reads ``empty``."""

    def __init__(self, nodes: list[int], rel: FloatArray, scans: list[FloatArray], digest: bytes, free_misses: int,
                 free_clearance: float, *, with_empty: bool = True) -> None:
        self.nodes = nodes
        self.rel = rel
        self.scans = scans
        self.digest = digest
        self._free_misses = free_misses
        self._free_clearance = free_clearance
        self._with_empty = with_empty  # build ``empty`` with ``free`` (else only when it is read)
        self._free: tuple[FloatArray, NDArray[np.bool_], NDArray[np.bool_] | None] | None = None
        self.thinned: FloatArray | None = None  # the cloud thinned to 0.1 m (SubmapVerifier._thinned), on first use
        self.probe: FloatArray | None = None  # the ambiguity landscape's probe points (SubmapVerifier._probe)

    @cached_property
    def cloud(self) -> FloatArray:
        """The nodes' scans in the centre's frame, voxel-downsampled to 5 cm."""
        pts = [transform_points(r, scan) for r, scan in zip(self.rel, self.scans)]
        return voxel_downsample(np.vstack(pts), 0.05) if pts else np.zeros((0, 2))

    @cached_property
    def tree(self) -> cKDTree:
        return cKDTree(self.cloud if len(self.cloud) else np.zeros((1, 2)))

    def _grids(self, *, with_empty: bool) -> tuple[FloatArray, NDArray[np.bool_], NDArray[np.bool_] | None]:
        if self._free is None or (with_empty and self._free[2] is None):
            self._free = _free_space(self.rel, self.scans, self.cloud, self._free_misses, self._free_clearance,
                                     with_empty=with_empty)
        return self._free

    @property
    def free_origin(self) -> FloatArray:
        """Cell (0, 0) of ``free`` and ``empty``."""
        return self._grids(with_empty=self._with_empty)[0]

    @property
    def free(self) -> NDArray[np.bool_]:
        """Cells of _FREE_RES the submap's beams crossed, away from any of its points."""
        return self._grids(with_empty=self._with_empty)[1]

    @property
    def empty(self) -> NDArray[np.bool_]:
        """Cells of ``free``'s grid crossed by closures.free_misses scans, never hit nearby."""
        got = self._grids(with_empty=True)[2]
        assert got is not None
        return got


def hit_miss_counts(rel: FloatArray, scans: list[FloatArray], lo: FloatArray, shape: tuple[int, ...]
                    ) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """Per cell (``_FREE_RES``, cell (0, 0) at ``lo``) the number of ``scans`` (each from its node's pose ``rel``)
    with a return in it (hits) and with a beam through it and no return in it (misses): each scan votes once per
    cell, a hit before a miss, as a probability grid's update does. Beams count up to ``_FREE_RAY_MAX``, short of
    their return by ``_FREE_END_GAP``.

    The beams' cells of every scan are computed at once (element-wise, the same values as scan by scan) and counted
    by :func:`mapping.filter.free_space_kernel.count_votes`; a beam cell outside the grid (which the per-scan
    version's flat indexing would wrap) sends the call to :func:`_hit_miss_counts_numpy`, the same counts scan by
    scan."""
    from mapping.filter.free_space_kernel import beam_cells, count_votes  # numba only in processes that verify

    used = [(r, pts) for r, pts in zip(rel, scans) if len(pts)]
    cells = int(np.prod(shape))
    if not used:
        return np.zeros(shape, dtype=np.int32), np.zeros(shape, dtype=np.int32)
    steps = _FREE_RES * np.arange(1, int(_FREE_RAY_MAX / _FREE_RES) + 1)
    ny = shape[1]
    ends = np.vstack([transform_points(r, pts) for r, pts in used])
    counts = np.array([len(pts) for _, pts in used])
    at = np.repeat(np.array([r[:2] for r, _ in used]), counts, axis=0)
    d = ends - at
    length = np.hypot(d[:, 0], d[:, 1])
    unit = d / np.maximum(length, 1e-9)[:, None]
    ray_keys = beam_cells(at, unit, length, steps, _FREE_END_GAP, np.asarray(lo, dtype=float), _FREE_RES, ny)
    if len(ray_keys) and (ray_keys.min() < 0 or ray_keys.max() >= cells):
        return _hit_miss_counts_numpy(rel, scans, lo, shape)
    end = np.floor((ends - lo) / _FREE_RES).astype(np.int64)
    inside = (end >= 0).all(axis=1) & (end[:, 0] < shape[0]) & (end[:, 1] < ny)
    scan_of = np.repeat(np.arange(len(used)), counts)
    starts = np.concatenate([[0], np.cumsum(counts)])
    end_starts = np.searchsorted(scan_of[inside], np.arange(len(used) + 1)).astype(np.int64)
    per_beam = (steps[None, :] < (length[:, None] - _FREE_END_GAP)).sum(axis=1)
    ray_starts = np.concatenate([[0], np.cumsum(per_beam)])[starts].astype(np.int64)
    hits, misses = count_votes(end[inside, 0] * ny + end[inside, 1], end_starts, ray_keys, ray_starts, cells)
    return hits.reshape(shape), misses.reshape(shape)


def _hit_miss_counts_numpy(rel: FloatArray, scans: list[FloatArray], lo: FloatArray, shape: tuple[int, ...]
                           ) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """:func:`hit_miss_counts` scan by scan with ``np.unique`` (the straightforward computation, kept as the
    reference and for beams that leave the grid)."""
    hits = np.zeros(shape, dtype=np.int32)
    misses = np.zeros(shape, dtype=np.int32)
    steps = _FREE_RES * np.arange(1, int(_FREE_RAY_MAX / _FREE_RES) + 1)
    ny = shape[1]
    for r, pts in zip(rel, scans):
        if len(pts) == 0:
            continue
        ends = transform_points(r, pts)
        d = ends - r[:2]
        length = np.hypot(d[:, 0], d[:, 1])
        unit = d / np.maximum(length, 1e-9)[:, None]
        ok = steps[None, :] < (length[:, None] - _FREE_END_GAP)
        xy = r[:2] + unit[:, None, :] * steps[None, :, None]
        ray = np.floor((xy[ok] - lo) / _FREE_RES).astype(np.int64)
        end = np.floor((ends - lo) / _FREE_RES).astype(np.int64)
        end = end[(end >= 0).all(axis=1) & (end[:, 0] < shape[0]) & (end[:, 1] < ny)]
        hit_cells = np.unique(end[:, 0] * ny + end[:, 1])
        miss_cells = np.setdiff1d(np.unique(ray[:, 0] * ny + ray[:, 1]), hit_cells, assume_unique=True)
        hits.reshape(-1)[hit_cells] += 1
        misses.reshape(-1)[miss_cells] += 1
    return hits, misses


def free_space(rel: FloatArray, scans: list[FloatArray], cloud: FloatArray, min_misses: int = 1,
               clearance: float = 0.0) -> tuple[FloatArray, NDArray[np.bool_], NDArray[np.bool_]]:
    """The grid origin, the cells (``_FREE_RES``) the beams of ``scans`` (each from its node's pose ``rel``) pass
    through (:func:`hit_miss_counts`) away from any point of ``cloud`` (one cell): what the submap saw to be
    empty; and of those the cells crossed by at least ``min_misses`` scans whose centre lies at least
    ``clearance`` (metres) from every cell any scan hit."""
    lo, free, empty = _free_space(rel, scans, cloud, min_misses, clearance, with_empty=True)
    assert empty is not None
    return lo, free, empty


def _free_space(rel: FloatArray, scans: list[FloatArray], cloud: FloatArray, min_misses: int, clearance: float, *,
                with_empty: bool) -> tuple[FloatArray, NDArray[np.bool_], NDArray[np.bool_] | None]:
    """:func:`free_space`; the third grid (and the distance transform it takes) only ``with_empty``, else None."""
    if len(cloud) == 0:
        return np.zeros(2), np.zeros((1, 1), dtype=bool), np.zeros((1, 1), dtype=bool)
    lo = np.minimum(cloud.min(axis=0), rel[:, :2].min(axis=0)) - 1.0
    hi = np.maximum(cloud.max(axis=0), rel[:, :2].max(axis=0)) + 1.0
    shape = tuple(int(v) for v in np.ceil((hi - lo) / _FREE_RES).astype(int) + 1)
    hits, misses = hit_miss_counts(rel, scans, lo, shape)
    occ = np.zeros(shape, dtype=bool)
    ij = np.floor((cloud - lo) / _FREE_RES).astype(np.int64)
    occ[ij[:, 0], ij[:, 1]] = True
    near_occ = ndimage.binary_dilation(occ, iterations=1)
    free = (misses > 0) & ~near_occ
    if not with_empty:
        return lo, free, None
    from mapping.filter.distance_kernel import distance_transform  # numba only in processes that verify

    depth = distance_transform(hits == 0) * _FREE_RES  # scipy's distance_transform_edt, bit for bit
    empty = (misses >= min_misses) & ~near_occ & (depth >= clearance)
    return lo, free, empty


def conflict(points: FloatArray, origin: FloatArray, free: NDArray[np.bool_]) -> float:
    """Share of ``points`` (already in the grid's frame) that land in cells ``free`` marks as seen empty."""
    if len(points) == 0:
        return 0.0
    ij = np.floor((points - origin) / _FREE_RES).astype(np.int64)
    inside = (ij[:, 0] >= 0) & (ij[:, 1] >= 0) & (ij[:, 0] < free.shape[0]) & (ij[:, 1] < free.shape[1])
    hit = np.zeros(len(points), dtype=bool)
    hit[inside] = free[ij[inside, 0], ij[inside, 1]]
    return float(hit.mean())


def in_cells(points: FloatArray, origin: FloatArray, cells: NDArray[np.bool_]) -> FloatArray:
    """The ``points`` (in the grid's frame) that land in cells ``cells`` marks."""
    ij = np.floor((points - origin) / _FREE_RES).astype(np.int64)
    inside = (ij[:, 0] >= 0) & (ij[:, 1] >= 0) & (ij[:, 0] < cells.shape[0]) & (ij[:, 1] < cells.shape[1])
    keep = np.zeros(len(points), dtype=bool)
    keep[inside] = cells[ij[inside, 0], ij[inside, 1]]
    return points[keep]


def longest_run(points: FloatArray, link: float = _RUN_LINK) -> float:
    """Length (metres, diagonal of the bounding box) of the longest run of ``points``: the connected components of
    points within ``link`` of each other. Isolated returns make runs of about zero; a wall makes a long one. The
    components by :func:`mapping.filter.components_kernel.component_boxes` (the same boxes as
    :func:`_longest_run_sparse`)."""
    if len(points) < 2:
        return 0.0
    from mapping.filter.components_kernel import component_boxes  # numba only in processes that verify

    pairs = cKDTree(points).query_pairs(link, output_type="ndarray")
    lo, hi = component_boxes(np.ascontiguousarray(points, dtype=np.float64), pairs.astype(np.int64).reshape(-1, 2))
    return float(np.hypot(*(hi - lo).T).max())


def _longest_run_sparse(points: FloatArray, link: float = _RUN_LINK) -> float:
    """:func:`longest_run` by a sparse matrix and scipy's ``connected_components`` (the straightforward
    computation, kept as the reference)."""
    if len(points) < 2:
        return 0.0
    pairs = cKDTree(points).query_pairs(link, output_type="ndarray")
    n = len(points)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    lo = np.full((labels.max() + 1, 2), np.inf)
    hi = np.full((labels.max() + 1, 2), -np.inf)
    np.minimum.at(lo, labels, points)
    np.maximum.at(hi, labels, points)
    return float(np.hypot(*(hi - lo).T).max())


class SubmapVerifier:
    """Submaps of the tour's nodes along the registered odometry chain and the verdicts of closures on them,
    cached (shared by every particle)."""

    def __init__(self, config: SemmapConfig, store: NodeStore, *, all_fields: bool = True) -> None:
        self.config = config
        self.store = store
        #: measure the contradicting runs (``SubmapVerdict.run``, ``node_run``; the submaps' ``empty`` grids) in
        #: either conflict mode; else only where a test reads them (``closures.conflict_mode = "runs"``), NaN otherwise
        self.measures_runs = all_fields or config.closures.conflict_mode == "runs"
        self._submaps = Lru(64)
        self._fields = Lru(16)
        self._verdicts = Lru(1024)
        #: verdicts by the bytes of their inputs, across node counts (mapping/filter/verification_memo.py)
        self.memo = VerificationMemo()
        #: the ambiguity landscape's two peaks by the bytes of their inputs (:meth:`_landscape`)
        self.landscapes = VerificationMemo()

    def _submap(self, centre: int) -> _Submap:
        k = self.config.closures.submap_nodes
        last = len(self.store.nodes) - 1
        lo, hi = max(0, centre - k), min(last, centre + k)
        key = (centre, lo, hi)
        sub = self._submaps.get(key)
        if sub is None:
            nodes = list(range(lo, hi + 1))
            rel = chain_poses(self.store, centre, lo, hi)
            scans = [self.store.nodes[n].points for n in nodes]
            cfg = self.config.closures
            sub = _Submap(nodes, rel, scans, submap_digest(centre, nodes, rel, scans), cfg.free_misses,
                          cfg.free_clearance, with_empty=self.measures_runs)
            self._submaps.put(key, sub)
        return sub

    def _fitness(self, ref: _Submap, points: FloatArray, pose: FloatArray) -> float:
        if len(points) == 0:
            return 0.0
        d, _ = ref.tree.query(transform_points(pose, points), k=1,
                              distance_upper_bound=self.config.scan_match.inlier_distance)
        return float(np.isfinite(d).mean())

    def verify(self, ref_node: int, cur_node: int, pose: FloatArray, window_xy: float) -> SubmapVerdict:
        """The tests for the closure "``cur_node`` lies at ``pose`` in ``ref_node``'s frame"; ``window_xy`` the match's
        translation window (metres), over which the ambiguity landscape is searched (at most 2 m)."""
        bucket = tuple(np.round(np.asarray(pose) / np.array([0.05, 0.05, 0.01])).astype(int).tolist())
        key = (ref_node, cur_node, bucket, round(window_xy, 1), len(self.store.nodes))
        verdict = self._verdicts.get(key)
        if verdict is None:
            at = np.asarray(pose, dtype=float)
            # The same inputs' bytes as an earlier call (a later round, the tour longer by some nodes): its verdict.
            same = call_digest("verdict", self._submap(ref_node).digest, self._submap(cur_node).digest, at, window_xy)
            verdict = self.memo.get_or_compute(same, lambda: self._verify(ref_node, cur_node, at, window_xy))
            self._verdicts.put(key, verdict)
        return verdict

    def ambiguity(self, ref_node: int, cur_node: int, pose: FloatArray, window_xy: float) -> tuple[float, float]:
        """The ambiguity test's two peaks alone (``closures.spatial_ambiguity_nodes``): the best correlative score of
        ``cur_node``'s submap within ``closures.ambiguity_radius`` of ``pose`` and the best beyond it, over the
        match's translation window (at most 2 m), as :meth:`verify` computes them."""
        key = ("ambiguity", ref_node, cur_node,
               tuple(np.round(np.asarray(pose) / np.array([0.05, 0.05, 0.01])).astype(int).tolist()),
               round(window_xy, 1), len(self.store.nodes))
        got = self._verdicts.get(key)
        if got is None:
            got = self._landscape(ref_node, self._submap(ref_node), self._submap(cur_node), np.asarray(pose, dtype=float),
                                  min(window_xy, 2.0))
            self._verdicts.put(key, got)
        return got  # type: ignore[no-any-return]

    def _verify(self, ref_node: int, cur_node: int, pose: FloatArray, window_xy: float) -> SubmapVerdict:
        cfg = self.config.closures
        ref, cur = self._submap(ref_node), self._submap(cur_node)
        threshold = float(cfg.submap_fitness or 0.0)
        score = self._fitness(ref, self._thinned(cur), pose)
        # The chain: consecutive nodes around cur_node whose own scans agree with the reference submap.
        runs = cfg.conflict_mode == "runs"
        measure = self.measures_runs
        agree, worst, worst_run = [], 0.0, 0.0 if measure else math.nan
        for n, r in zip(cur.nodes, cur.rel):
            at = compose(pose, r)
            scan = transform_points(at, self.store.nodes[n].points)
            seen_free = conflict(scan, ref.free_origin, ref.free)
            worst = max(worst, seen_free)
            if measure:
                run = longest_run(in_cells(scan, ref.free_origin, ref.empty))
                worst_run = max(worst_run, run)
            clear = run < cfg.conflict_run if runs else seen_free <= cfg.node_conflict_max
            agree.append(self._fitness(ref, self.store.nodes[n].points, at) >= threshold and clear)
        centre = cur.nodes.index(cur_node)
        chain = 0
        if agree[centre]:
            lo = hi = centre
            while lo > 0 and agree[lo - 1]:
                lo -= 1
            while hi < len(agree) - 1 and agree[hi + 1]:
                hi += 1
            chain = hi - lo + 1
        peak, second = self._landscape(ref_node, ref, cur, pose, min(window_xy, 2.0))
        turned = 0.0
        if self.config.place_recognition.turned_alternative_ratio is not None:
            turned = self.turned_score(ref_node, ref, cur, pose,
                                       min(window_xy, self.config.place_recognition.turned_alternative_window_m))
        # Free-space contradiction, both ways: points of one submap where the other saw empty space.
        cur_in_ref = transform_points(pose, self._thinned(cur))
        ref_in_cur = transform_points(inverse(pose), self._thinned(ref))
        seen = max(conflict(cur_in_ref, ref.free_origin, ref.free), conflict(ref_in_cur, cur.free_origin, cur.free))
        wall = max(longest_run(in_cells(cur_in_ref, ref.free_origin, ref.empty)),
                   longest_run(in_cells(ref_in_cur, cur.free_origin, cur.empty))) if measure else math.nan
        reasons = []
        if score < threshold:
            reasons.append(f"submap score {score:.2f} < {threshold:.2f}")
        if chain < cfg.chain_nodes:
            reasons.append(f"chain of {chain} agreeing nodes < {cfg.chain_nodes}")
        if peak <= 0.0 or second >= cfg.ambiguity_ratio * peak:
            reasons.append(f"ambiguous: second peak {second:.3f} vs {peak:.3f}")
        if runs:
            if worst_run >= cfg.conflict_run:
                reasons.append(f"a scan of the chain conflicts: a run of {worst_run:.2f} m >= {cfg.conflict_run:.2f}")
            if wall >= cfg.conflict_run:
                reasons.append(f"free-space conflict: a run of {wall:.2f} m >= {cfg.conflict_run:.2f}")
        else:
            if worst > cfg.node_conflict_max:
                reasons.append(f"a scan of the chain conflicts {worst:.2f} > {cfg.node_conflict_max:.2f}")
            if seen > cfg.conflict_max:
                reasons.append(f"free-space conflict {seen:.2f} > {cfg.conflict_max:.2f}")
        return SubmapVerdict(score, chain, peak, second, seen, worst, "; ".join(reasons), wall, worst_run, turned)

    def turned_score(self, ref_node: int, ref: _Submap, cur: _Submap, pose: FloatArray, half_xy: float) -> float:
        """The turned alternative (``place_recognition.turned_alternative_ratio``; beyond the paper and Karto): the
        best likelihood-field score of the current submap at ``pose`` turned by 180° about the submap's centroid
        (``turned_alternative_pivot = "node"``: about the current node itself), refined over the ambiguity landscape
        (±``half_xy``, ±10°). A straight corridor fits itself reversed, so a match there has an alternative turned by
        180° that the landscape around the match never reaches."""
        if len(cur.cloud) == 0:
            return 0.0
        c = cur.cloud.mean(axis=0) if self.config.place_recognition.turned_alternative_pivot == "centroid" else np.zeros(2)
        near, far = self._landscape(ref_node, ref, cur, compose(pose, np.array([2.0 * c[0], 2.0 * c[1], math.pi])),
                                    half_xy)
        return max(near, far)

    def _field(self, ref_node: int, ref: _Submap) -> tuple[FloatArray, FloatArray]:
        """The origin of the reference submap's likelihood-field grid and the field's values,
        ``exp(−½ (d / _FIELD_SIGMA)²)`` with ``d`` each cell's distance (metres) to the nearest submap point's cell,
        cached by the submap's digest. numpy's ``exp`` (and the arithmetic before it) gives an element the same
        bits in any contiguous array, so the values over the whole grid, taken once, are those :meth:`_landscape`
        took on the block of cells it read (checked on 15 000 blocks of 3 000 grids)."""
        got = self._fields.get(ref.digest)
        if got is None:
            margin = 3.0 * _FIELD_SIGMA + 2.5
            lo = ref.cloud.min(axis=0) - margin
            shape = tuple(int(v) for v in np.ceil((ref.cloud.max(axis=0) + margin - lo) / _FIELD_RES).astype(int) + 1)
            free = np.ones(shape, dtype=bool)
            ij = np.floor((ref.cloud - lo) / _FIELD_RES).astype(int)
            free[ij[:, 0], ij[:, 1]] = False
            from mapping.filter.distance_kernel import distance_transform  # numba only where it runs

            dist = distance_transform(free) * _FIELD_RES  # scipy's distance_transform_edt, bit for bit
            got = (lo, np.exp(-0.5 * (dist / _FIELD_SIGMA) ** 2))
            self._fields.put(ref.digest, got)
        return got

    def _landscape(self, ref_node: int, ref: _Submap, cur: _Submap, pose: FloatArray, half_xy: float
                   ) -> tuple[float, float]:
        """Best mean likelihood-field score of the current submap within ``closure_ambiguity_radius`` of ``pose``
        and best beyond it, over translations of ±``half_xy`` and rotations of ±10°.

        The points' cells are computed here; the field's values (:meth:`_field`, over the whole grid) and the mean per
        pose by :func:`mapping.filter.landscape_kernel.landscape_scores` (numpy's pairwise sum, the same bits as
        :func:`_landscape_scores_numpy`, kept as the reference)."""
        if len(ref.cloud) == 0 or len(cur.cloud) == 0:
            return 0.0, 0.0
        at = np.asarray(pose, dtype=np.float64)
        # The same two submaps' bytes, pose and window as an earlier landscape (another round, the ambiguity test of a
        # spatial proposal, a verdict's): its peaks.
        same = call_digest("landscape", ref.digest, cur.digest, at, half_xy)
        return self.landscapes.get_or_compute(same, lambda: self._landscape_peaks(ref_node, ref, cur, at, half_xy))

    def _landscape_peaks(self, ref_node: int, ref: _Submap, cur: _Submap, pose: FloatArray, half_xy: float
                         ) -> tuple[float, float]:
        """:meth:`_landscape`, computed."""
        origin, field = self._field(ref_node, ref)
        ix, iy, offs = _landscape_cells(origin, field.shape, self._probe(cur), pose, half_xy)
        from mapping.filter.landscape_kernel import landscape_scores  # numba only where it runs

        scores = landscape_scores(field.reshape(-1), ix, iy, field.shape[1])
        near = np.hypot(offs[:, None], offs[None, :]) <= self.config.closures.ambiguity_radius
        peak = float(scores[:, near].max())
        far = scores[:, ~near]
        return peak, float(far.max()) if far.size else 0.0

    def _probe(self, sub: _Submap) -> FloatArray:
        """The landscape's probe points of a submap: its cloud thinned to 0.1 m, at most ``_PROBE`` of them evenly
        spaced (cached with the submap)."""
        if sub.probe is None:
            pts = self._thinned(sub)
            if len(pts) > _PROBE:
                pts = pts[np.linspace(0, len(pts) - 1, _PROBE).astype(int)]
            sub.probe = pts
        return sub.probe

    @staticmethod
    def _thinned(sub: _Submap) -> FloatArray:
        """``voxel_downsample(sub.cloud, 0.1)``, computed once per submap."""
        if sub.thinned is None:
            sub.thinned = voxel_downsample(sub.cloud, 0.1)
        return sub.thinned


def _landscape_cells(origin: FloatArray, shape: tuple[int, ...], pts: FloatArray, pose: FloatArray, half_xy: float
                     ) -> tuple[NDArray[np.int64], NDArray[np.int64], FloatArray]:
    """The landscape's cells: ``ix[t, a, p]``, ``iy[t, b, p]``, the row and column (clipped to the grid of
    ``shape``, cell (0, 0) at ``origin``) of probe point ``p`` turned to rotation ``t`` of ±10° about ``pose`` and
    moved by translation offset ``a`` in x and ``b`` in y (``offs``, ±``half_xy``)."""
    n_xy = int(round(half_xy / _STEP_XY))
    offs = _STEP_XY * np.arange(-n_xy, n_xy + 1)
    thetas = pose[2] + _STEP_TH * np.arange(-round(_HALF_TH / _STEP_TH), round(_HALF_TH / _STEP_TH) + 1)
    nx, ny = shape
    ix = np.empty((len(thetas), len(offs), len(pts)), dtype=np.int64)
    iy = np.empty((len(thetas), len(offs), len(pts)), dtype=np.int64)
    for t, th in enumerate(thetas):
        c, s = math.cos(th), math.sin(th)
        wx = c * pts[:, 0] - s * pts[:, 1] + pose[0]
        wy = s * pts[:, 0] + c * pts[:, 1] + pose[1]
        ix[t] = np.clip(np.round((wx[None, :] + offs[:, None] - origin[0]) / _FIELD_RES).astype(np.int64), 0, nx - 1)
        iy[t] = np.clip(np.round((wy[None, :] + offs[:, None] - origin[1]) / _FIELD_RES).astype(np.int64), 0, ny - 1)
    return ix, iy, offs


def _landscape_scores_numpy(field: FloatArray, ix: NDArray[np.int64], iy: NDArray[np.int64]) -> FloatArray:
    """:func:`mapping.filter.landscape_kernel.landscape_scores` by ``np.take`` and ``mean`` (the straightforward
    computation, kept as the reference): ``scores[t, a, b]`` the mean of ``field[ix[t, a, p], iy[t, b, p]]``."""
    ny = field.shape[1]
    flat = field.reshape(-1)
    return np.stack([np.take(flat, ix[t][:, None, :] * ny + iy[t][None, :, :]).mean(axis=-1) for t in range(len(ix))])


def ambiguous_pairs(world_poses: list[FloatArray], scores: list[float], *, radius: float, ratio: float) -> set[int]:
    """Indices of closures of one node set (one region's round) that place it at two different places (world
    poses more than ``2 · radius`` apart) with scores within ``ratio`` of each other: neither is accepted outright."""
    out: set[int] = set()
    for i in range(len(world_poses)):
        for j in range(i + 1, len(world_poses)):
            far = math.hypot(*(world_poses[i][:2] - world_poses[j][:2])) > 2.0 * radius
            close = min(scores[i], scores[j]) >= ratio * max(scores[i], scores[j])
            if far and close:
                out |= {i, j}
    return out
