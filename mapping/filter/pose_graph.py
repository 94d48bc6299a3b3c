"""One particle's pose graph on iSAM2 (ICRA 2014 §IV-B, eq. 12).

Each particle of the Rao-Blackwellised filter keeps the Gaussian over its node poses
``p(X_t | G_t, z^t, u^t) = N⁻¹(X_t; Σ⁻¹, η)`` in an incremental smoother. The paper uses iSAM
(Kaess et al. 2008); this uses its successor iSAM2 (Bayes tree, fluid relinearisation) through gtsam,
with ``Pose2`` variables keyed by the node id.

Noise models (a choice; the paper gives none): an odometry edge of translation ``d`` and turn ``φ`` has
``σ_xy = max(floor_xy, k_t·d)`` and ``σ_θ = max(floor_θ, k_r·|φ| + k_θt·d)`` (:class:`PoseGraphConfig`);
a scan-match constraint uses the matcher's information matrix (or sigmas), optionally wrapped in a
Huber kernel so one wrong accepted edge cannot drag the whole graph. Covariances and information are
in gtsam's ``Pose2`` tangent order ``(x, y, θ)`` in the body frame, as g2o's.

Copies: ``gtsam.ISAM2(other)`` deep-copies the Bayes tree (tested: updating the copy leaves the parent
unchanged), so :meth:`PoseGraph.copy` costs about a millisecond at 1000 nodes; :attr:`factors` keeps every
factor for replay (:meth:`PoseGraph.rebuild`) and export.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import gtsam
import numpy as np
from numpy.typing import ArrayLike, NDArray

from mapping.config import PoseGraphConfig
from mapping.geometry import between, compose, inverse
from mapping.io.g2o import G2OEdge, G2OGraph, write_g2o

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FactorRecord:
    """One factor as added, enough to rebuild the graph or export it."""

    #: ``"local"``: a node-to-node match of the final refinement (:mod:`mapping.filter.final_refine`), not a region edge
    kind: Literal["prior", "odometry", "constraint", "local"]
    keys: tuple[int, ...]
    measurement: FloatArray  # prior pose, or relative pose of keys[1] in keys[0]'s frame
    information: FloatArray  # (3, 3)
    huber: float | None = None


def odometry_sigmas(relative: ArrayLike, *, config: PoseGraphConfig | None = None) -> FloatArray:
    """Sigmas ``(σx, σy, σθ)`` of an odometry edge: proportional to distance and turn, with floors."""
    cfg = config or PoseGraphConfig()
    r = np.asarray(relative, dtype=float)
    d = math.hypot(r[0], r[1])
    s_xy = max(cfg.odom_trans_floor, cfg.odom_trans_per_m * d)
    s_th = max(cfg.odom_rot_floor, cfg.odom_rot_per_rad * abs(r[2]) + cfg.odom_rot_per_m * d)
    return np.array([s_xy, s_xy, s_th])


def calibrated_sigmas(sigmas: ArrayLike, *, config: PoseGraphConfig | None = None) -> FloatArray:
    """An odometry edge's sigmas ``(σx, σy, σθ)`` as every consumer of the consecutive edges uses them: the heading
    sigma times ``config.odometry_heading_sigma_scale`` (unchanged when it is None).

    Beyond the paper (issue 18 items 3-4): a registered edge's scan-match information is right over one step but
    over-confident over a loop, where small heading errors of many steps add up. Against the Radish corrected logs
    (``benchmarks.mapping.robust_diagnosis --chain``) the registered chain's χ² over true loops has median 35 (Intel)
    and 21 (FR079) for 2.37 expected; scaling the heading sigma alone by 3.9 / 3.0 calibrates it, scaling x/y
    changes little (benchmarks/results/notes/issue18-loops.md)."""
    s = np.asarray(sigmas, dtype=float).reshape(3).copy()
    cfg = config or PoseGraphConfig()
    if cfg.odometry_heading_sigma_scale is not None:
        s[2] *= cfg.odometry_heading_sigma_scale
    return s


def _info_from(information: ArrayLike | None, sigmas: ArrayLike | None) -> FloatArray:
    if information is not None:
        info = np.asarray(information, dtype=float).reshape(3, 3)
        return 0.5 * (info + info.T)
    if sigmas is None:
        raise ValueError("information or sigmas: one is required")
    s = np.asarray(sigmas, dtype=float).reshape(3)
    if (s <= 0).any():
        raise ValueError("sigmas: must be positive")
    return np.diag(1.0 / s**2)


def _noise(info: FloatArray, huber: float | None) -> gtsam.noiseModel.Base:
    base = gtsam.noiseModel.Gaussian.Information(info)
    if huber is None:
        return base
    return gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(huber), base)


def _pose2(p: ArrayLike) -> gtsam.Pose2:
    x, y, th = (float(v) for v in np.asarray(p, dtype=float).reshape(3))
    return gtsam.Pose2(x, y, th)


def _arr(p: gtsam.Pose2) -> FloatArray:
    return np.array([p.x(), p.y(), p.theta()])


class PoseGraph:
    """Incremental SE(2) pose graph of one particle (iSAM2). Factors are buffered until :meth:`update`;
    reading an estimate flushes the buffer first."""

    def __init__(self, *, config: PoseGraphConfig | None = None) -> None:
        self.config = config or PoseGraphConfig()
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(self.config.relinearize_threshold)
        params.relinearizeSkip = self.config.relinearize_skip
        params.setFactorization(self.config.factorization)
        self._isam = gtsam.ISAM2(params)
        self.factors: list[FactorRecord] = []
        self._slots: list[int] = []  # iSAM2 factor index of each record handed to iSAM2 (records in order)
        self.initial: dict[int, FloatArray] = {}
        self._graph = gtsam.NonlinearFactorGraph()
        self._values = gtsam.Values()
        self._estimates: dict[int, FloatArray] | None = {}
        self._est_array: FloatArray | None = np.zeros((0, 3))  # read-only (K, 3) in key order, or None when stale
        self._cov: dict[int, FloatArray] = {}
        self._rel_cov: dict[tuple[int, int], FloatArray] = {}  # relative_covariance(a, b), until the graph changes

    # --- building ---------------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self.initial)

    def __contains__(self, key: int) -> bool:
        return key in self.initial

    @property
    def keys(self) -> list[int]:
        return sorted(self.initial)

    def add_node(
        self,
        key: int,
        initial_pose: ArrayLike,
        *,
        odometry_from: int | None = None,
        relative: ArrayLike | None = None,
        sigmas: ArrayLike | None = None,
        information: ArrayLike | None = None,
    ) -> None:
        """Add node ``key`` at ``initial_pose`` (map frame).

        With ``odometry_from`` an odometry edge is added (``relative`` defaults to the motion between the
        two initial poses; its noise is ``information`` ``(3, 3)`` as given, else ``sigmas``, else
        :func:`odometry_sigmas`, either through :func:`calibrated_sigmas`). Without it the node is anchored by
        a prior: the first node with ``config.prior_sigmas``, any later one only if ``sigmas`` or ``information`` are given (an
        unanchored, unconnected node would make the system singular).
        """
        if key in self.initial:
            raise ValueError(f"key: node {key} already exists")
        pose = np.asarray(initial_pose, dtype=float).reshape(3)
        if odometry_from is None:
            if self.initial and sigmas is None and information is None:
                raise ValueError(f"odometry_from: node {key} needs an odometry edge or prior sigmas")
            info = _info_from(information, sigmas if sigmas is not None else self.config.prior_sigmas)
            rec = FactorRecord("prior", (key,), pose.copy(), info)
        else:
            if odometry_from not in self.initial:
                raise ValueError(f"odometry_from: node {odometry_from} does not exist")
            rel = (
                np.asarray(relative, dtype=float).reshape(3)
                if relative is not None
                else between(self.initial[odometry_from], pose)
            )
            if information is None:
                # One place for the odometry noise rule: the calibration applies to given and model sigmas alike.
                sigmas = calibrated_sigmas(odometry_sigmas(rel, config=self.config) if sigmas is None else sigmas,
                                           config=self.config)  # fmt: skip
            rec = FactorRecord("odometry", (odometry_from, key), rel.copy(), _info_from(information, sigmas))
        self.initial[key] = pose
        self._values.insert(key, _pose2(pose))
        self._push(rec)

    def add_constraint(
        self,
        a: int,
        b: int,
        relative: ArrayLike,
        *,
        information: ArrayLike | None = None,
        sigmas: ArrayLike | None = None,
        huber: float | None | Literal["default"] = "default",
    ) -> None:
        """A scan-match edge: pose of ``b`` in ``a``'s frame, with ``information`` ``(3, 3)`` or ``sigmas``.

        ``huber`` is the kernel threshold in sigmas (``"default"``: ``config.constraint_huber``; None: Gaussian).
        """
        for k in (a, b):
            if k not in self.initial:
                raise ValueError(f"constraint: node {k} does not exist")
        k_h = self.config.constraint_huber if huber == "default" else huber
        rel = np.asarray(relative, dtype=float).reshape(3)
        self._push(FactorRecord("constraint", (a, b), rel.copy(), _info_from(information, sigmas), k_h))

    def _push(self, rec: FactorRecord) -> None:
        self.factors.append(rec)
        self._graph.add(gtsam_factor(rec))
        self._stale()

    # --- solving ----------------------------------------------------------------------------

    def update(self, *, iterations: int = 1) -> None:
        """Hand buffered factors to iSAM2, then ``iterations − 1`` extra relinearisation passes
        (useful after a loop closure, where one Gauss-Newton step is not enough)."""
        result = self._isam.update(self._graph, self._values)
        self._slots.extend(int(i) for i in result.getNewFactorsIndices())
        self._graph = gtsam.NonlinearFactorGraph()
        self._values = gtsam.Values()
        for _ in range(max(iterations, 1) - 1):
            self._isam.update()
        self._stale()

    def _stale(self) -> None:
        """The graph changed: cached estimates and covariances are out of date."""
        self._estimates = None
        self._est_array = None
        self._cov.clear()
        self._rel_cov.clear()

    def _flush(self) -> None:
        if self._graph.size() or self._values.size():
            self.update()

    def estimates(self) -> dict[int, FloatArray]:
        """Current mean pose of every node, ``{key: (3,)}``."""
        if self._estimates is None:
            arr = self._estimate_rows()
            self._estimates = dict(zip(self.keys, arr))  # read-only row views, shared with copies and callers
        return dict(self._estimates)

    def _estimate_rows(self) -> FloatArray:
        """Read-only ``(K, 3)`` estimate in key order, read from iSAM2 in one call (``extractPose2`` walks
        the Values in key order; every value is a Pose2) and kept until the graph changes."""
        self._flush()
        if self._est_array is None:
            arr = np.asarray(gtsam.utilities.extractPose2(self._isam.calculateEstimate()), dtype=float).reshape(-1, 3)
            arr.setflags(write=False)
            self._est_array = arr
        return self._est_array

    def estimate(self, key: int) -> FloatArray:
        """Current mean pose of one node ``(3,)``; cheaper than :meth:`estimates` (one variable only)."""
        self._flush()
        if self._estimates is not None:
            return self._estimates[key].copy()
        if key not in self.initial:
            raise KeyError(key)
        return _arr(self._isam.calculateEstimatePose2(key))

    def estimate_array(self) -> FloatArray:
        """Mean poses ``(K, 3)`` in key order (:attr:`keys`)."""
        return self._estimate_rows().copy()

    def latest_estimate(self, key: int) -> FloatArray:
        """Mean pose of one node straight from iSAM2, without re-reading every other node (O(1) in the graph size)."""
        self._flush()
        if self._estimates is not None and key in self._estimates:
            return self._estimates[key].copy()
        return _arr(self._isam.calculateEstimatePose2(key))

    def marginal_covariance(self, key: int, *, frame: Literal["body", "world"] = "body") -> FloatArray:
        """Marginal ``(3, 3)`` covariance of ``key``: iSAM2's body-frame ``x, y, θ``, or rotated into the
        map frame by the node's heading (``frame="world"``, e.g. for a position ellipse).

        Cost: iSAM2 recovers it from the Bayes tree by walking the clique path to the root (cached
        shortcuts), roughly O(depth · clique size³) — milliseconds for long chains; cached here until the
        next change of the graph.
        """
        self._flush()
        if key not in self._cov:
            self._cov[key] = np.array(self._isam.marginalCovariance(key))
        cov = self._cov[key].copy()
        if frame == "world":
            th = self.estimate(key)[2]
            rot = np.eye(3)
            rot[:2, :2] = [[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]]
            cov = rot @ cov @ rot.T
        return cov

    def relative_covariance(self, a: int, b: int) -> FloatArray:
        """``(3, 3)`` covariance of node ``b``'s pose relative to node ``a`` (``a⁻¹·b``), from iSAM2's joint
        marginal of the two nodes; its (x, y) block is rotated into the map frame (by ``b``'s heading), so it
        can be projected on the map-frame line between the nodes (eq. 8).

        Unlike Σ_a + Σ_b it keeps the nodes' cross-covariance: two nodes that are uncertain in the anchor
        frame but close along the chain, or tied by a loop closure, get the small relative uncertainty they
        really have. First order: with right perturbations T·Exp(δ), δ_rel = −Ad(rel⁻¹)·δ_a + δ_b.
        About 0.1-0.7 ms per pair; the two marginals come with it (cached for :meth:`marginal_covariance`).
        """
        return self.relative_covariances([(a, b)])[0]

    def relative_covariances(self, pairs: list[tuple[int, int]]) -> list[FloatArray]:
        """:meth:`relative_covariance` of several pairs from ONE joint marginal of all their nodes (a 10-node
        joint costs about what two pairs do); pairs already known since the graph last changed are not asked."""
        self._flush()
        todo = sorted({k for a, b in pairs if a != b and (a, b) not in self._rel_cov for k in (a, b)})
        if todo:
            joint = np.asarray(self._isam.jointMarginalCovariance(todo).fullMatrix())
            at = {k: 3 * i for i, k in enumerate(todo)}  # blocks in the order asked
            for k, i in at.items():
                # Diagonal blocks are the marginals (equal to marginalCovariance to rounding): kept, so a following
                # marginal_covariance(k) costs nothing.
                self._cov.setdefault(k, joint[i : i + 3, i : i + 3].copy())
            for a, b in pairs:
                if a == b or (a, b) in self._rel_cov:
                    continue
                idx = np.r_[at[a] : at[a] + 3, at[b] : at[b] + 3]
                self._rel_cov[(a, b)] = self._relative(a, b, joint[np.ix_(idx, idx)])
        return [np.zeros((3, 3)) if a == b else self._rel_cov[(a, b)].copy() for a, b in pairs]

    def _relative(self, a: int, b: int, joint: FloatArray) -> FloatArray:
        """First-order covariance of ``a⁻¹·b`` from the ``(6, 6)`` joint marginal of ``(a, b)``, map-frame (x, y)."""
        pa, pb = self.estimate(a), self.estimate(b)
        x, y, th = inverse(between(pa, pb))
        c, s = math.cos(th), math.sin(th)
        adjoint = np.array([[c, -s, y], [s, c, -x], [0.0, 0.0, 1.0]])
        jac = np.hstack([-adjoint, np.eye(3)])
        cov = jac @ joint @ jac.T
        rot = np.eye(3)
        cb, sb = math.cos(pb[2]), math.sin(pb[2])
        rot[:2, :2] = [[cb, -sb], [sb, cb]]
        cov = rot @ cov @ rot.T
        return 0.5 * (cov + cov.T)

    def chi2(self, position: int) -> float:
        """Squared Mahalanobis error of record ``factors[position]`` at the current estimate, without its robust
        kernel (2 × the Gaussian factor's error)."""
        rec = self.factors[position]
        if rec.kind == "prior":
            raise ValueError("chi2: only between-factors")
        a, b = rec.keys
        values = gtsam.Values()
        values.insert(a, _pose2(self.estimate(a)))
        values.insert(b, _pose2(self.estimate(b)))
        plain = FactorRecord(rec.kind, rec.keys, rec.measurement, rec.information, None)
        return 2.0 * float(gtsam_factor(plain).error(values))

    def remove(self, position: int) -> None:
        """Take record ``factors[position]`` (a constraint) out of the graph: iSAM2 drops the factor and
        re-solves; later records keep their order."""
        if self.factors[position].kind != "constraint":
            raise ValueError("remove: only scan-match constraints can be removed")
        self._flush()
        self._isam.update(gtsam.NonlinearFactorGraph(), gtsam.Values(), [self._slots[position]])
        del self.factors[position]
        del self._slots[position]
        self._stale()

    def gnc_weights(self, inlier_chi2: float, *, odometry_sigma_scale: float | None = None) -> dict[int, float]:
        """Graduated non-convexity over the whole graph (Yang et al. 2020, gtsam's ``GncOptimizer`` on
        Gauss-Newton, truncated least squares): every prior and odometry record is a known inlier, each
        constraint a candidate outlier whose squared Mahalanobis error (without its Huber kernel) is bounded by
        ``inlier_chi2``. Starts from iSAM2's estimate. With ``odometry_sigma_scale`` the odometry factors get the
        motion model's sigmas (:func:`odometry_sigmas` of their measurement) times it instead of their own
        information (:meth:`motion_model_records`). Returns ``{position in factors: weight}`` for the
        constraints: about 1 for an inlier, about 0 for one the solve rejects (all 1 when the linear system is
        indeterminate). The graph is not changed."""
        graph = gtsam.NonlinearFactorGraph()
        inliers: list[int] = []
        records = self.factors if odometry_sigma_scale is None else self.motion_model_records(odometry_sigma_scale)
        for i, rec in enumerate(records):
            graph.add(gtsam_factor(FactorRecord(rec.kind, rec.keys, rec.measurement, rec.information, None)))
            if rec.kind != "constraint":
                inliers.append(i)
        values = gtsam.Values()
        for k, pose in zip(self.keys, self._estimate_rows()):
            values.insert(k, _pose2(pose))
        params = gtsam.GncGaussNewtonParams()
        params.setLossType(gtsam.GncLossType.TLS)
        params.setKnownInliers(inliers)
        gnc = gtsam.GncGaussNewtonOptimizer(graph, values, params)
        gnc.setInlierCostThresholds(0.5 * inlier_chi2)  # gtsam bounds the factor error, ½ χ²
        try:
            gnc.optimize()
        except RuntimeError:  # an indeterminate linear system (degenerate scans): nothing is decided
            return {i: 1.0 for i, rec in enumerate(self.factors) if rec.kind == "constraint"}
        weights = np.asarray(gnc.getWeights(), dtype=float)
        return {i: float(weights[i]) for i, rec in enumerate(self.factors) if rec.kind == "constraint"}

    def motion_model_records(self, sigma_scale: float) -> list[FactorRecord]:
        """:attr:`factors` with each odometry record's information replaced by the motion model's
        (:func:`odometry_sigmas` of its measurement, times ``sigma_scale``): a registered edge's scan-match
        information is right over one step and over-confident over a loop, where the residual errors of many
        steps add up systematically."""
        return [
            FactorRecord(r.kind, r.keys, r.measurement,
                         _info_from(None, sigma_scale * odometry_sigmas(r.measurement, config=self.config)), r.huber)
            if r.kind == "odometry" else r
            for r in self.factors
        ]  # fmt: skip

    def error(self) -> float:
        """Total weighted squared error ``½ Σ ‖e‖²_Σ`` of all factors at the current estimate."""
        self._flush()
        return float(self._isam.getFactorsUnsafe().error(self._isam.calculateEstimate()))

    # --- copying and export -----------------------------------------------------------------

    def copy(self) -> PoseGraph:
        """An independent copy (iSAM2's copy constructor deep-copies the Bayes tree)."""
        self._flush()
        new = PoseGraph.__new__(PoseGraph)
        new.config = self.config
        new._isam = gtsam.ISAM2(self._isam)
        new.factors = list(self.factors)  # records are immutable: a shallow list copy suffices
        new._slots = list(self._slots)
        new.initial = dict(self.initial)  # values are never mutated in place
        new._graph = gtsam.NonlinearFactorGraph()
        new._values = gtsam.Values()
        new._estimates = None if self._estimates is None else dict(self._estimates)
        new._est_array = self._est_array  # read-only: shared
        new._cov = dict(self._cov)
        new._rel_cov = dict(self._rel_cov)
        return new

    @classmethod
    def rebuild(
        cls, factors: list[FactorRecord], initial: dict[int, FloatArray], *, config: PoseGraphConfig | None = None
    ) -> PoseGraph:
        """A fresh graph replaying ``factors`` with ``initial`` poses (one batch iSAM2 update)."""
        g = cls(config=config)
        g.initial = {k: np.asarray(v, dtype=float).copy() for k, v in initial.items()}
        for k, v in g.initial.items():
            g._values.insert(k, _pose2(v))
        for rec in factors:
            g._push(rec)
        g.update()
        return g

    def to_g2o_graph(self) -> G2OGraph:
        """Current estimates as vertices, odometry and constraint factors as edges, priors as FIX."""
        est = self.estimates()
        edges = [
            G2OEdge(i=r.keys[0], j=r.keys[1], measurement=r.measurement, information=r.information)
            for r in self.factors
            if r.kind != "prior"
        ]
        fixed = [r.keys[0] for r in self.factors if r.kind == "prior"]
        return G2OGraph(vertices={k: est[k] for k in self.keys}, edges=edges, fixed=fixed)

    def to_g2o(self, path: str | Path) -> None:
        write_g2o(path, self.to_g2o_graph())


def gtsam_factor(rec: FactorRecord) -> gtsam.NonlinearFactor:
    noise = _noise(rec.information, rec.huber)
    if rec.kind == "prior":
        return gtsam.PriorFactorPose2(rec.keys[0], _pose2(rec.measurement), noise)
    return gtsam.BetweenFactorPose2(rec.keys[0], rec.keys[1], _pose2(rec.measurement), noise)


def from_g2o(graph: G2OGraph, *, config: PoseGraphConfig | None = None) -> PoseGraph:
    """Replay a g2o graph incrementally, as the mapper grows one: vertices in id order, each with its
    edges to earlier vertices, one iSAM2 update per vertex. A vertex is initialised by composing its
    odometry edge ``(k−1 → k)`` onto the current estimate; one with no such edge gets a vague prior
    (σ = 1000) at the previous estimate so the system stays solvable. The first vertex is anchored
    at the origin. Edges keep the file's information and no robust kernel."""
    by_last: dict[int, list[G2OEdge]] = {}
    for e in graph.edges:
        by_last.setdefault(max(e.i, e.j), []).append(e)
    pg = PoseGraph(config=config)
    prev: int | None = None
    for k in graph.ids():
        edges = by_last.get(k, [])
        odo = next((e for e in edges if e.i == prev and e.j == k), None)
        if prev is None:
            pg.add_node(k, np.zeros(3))
        elif odo is not None:
            guess = compose(pg.estimate(prev), odo.measurement)
            pg.add_node(k, guess, odometry_from=prev, relative=odo.measurement, information=odo.information)
        else:
            pg.add_node(k, pg.estimate(prev), sigmas=[1e3, 1e3, 1e3])
        for e in edges:
            if e is not odo:
                pg.add_constraint(e.i, e.j, e.measurement, information=e.information, huber=None)
        pg.update()
        prev = k
    return pg
