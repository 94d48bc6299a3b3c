"""The tour's nodes as every particle sees them: their scans, the odometry edge between consecutive nodes, and
every scan's pose in its node's frame (for the trajectory export). Part of the particles' shared evidence
(:mod:`mapping.filter.shared_evidence`).

The odometry edge of node k is the relative pose from node k-1 by odometry, or with
``nodes.register_consecutive`` by a scan match of the two nodes' scans (ICP from the odometry guess, kept when
it converges near it), with sigmas from the match's information plus a floor: the proposal's motion (step 1,
:mod:`mapping.filter.proposal`). With ``nodes.scan_odometry`` the guess is the laser odometry of every scan between
the two nodes (:mod:`mapping.filter.laser_odometry`), not the wheels'; with ``nodes.export_scan_odometry`` too the
exported trajectory registers each scan between two nodes to its node from its laser-odometry pose, not the wheels'.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mapping.config import SemmapConfig
from mapping.filter.chain_submap import node_submap
from mapping.filter.laser_odometry import ScanOdometry
from mapping.filter.laser_overlap import NodeScan
from mapping.filter.nodes import Node, PosedScan
from mapping.filter.odometry_noise import OdometryNoise
from mapping.filter.pose_graph import odometry_sigmas
from mapping.filter.reversed_odometry import ReversibleScanOdometry
from mapping.filter.scan_matching import (
    ReferenceScan,
    ScanMatchResult,
    fuse_with_prior,
    match_scans,
    prepare_reference,
    without_weak_axis,
)
from mapping.filter.weights import subsample
from mapping.geometry import between, compose, wrap_angle

FloatArray = NDArray[np.float64]
_REGISTER_POINTS = 90  # points of a scan registered to its node's scan
_EXPORT_MAX_SHIFT, _EXPORT_MAX_TURN = 0.3, 0.15  # m, rad: how far an exported in-between scan may move off its guess


def guess_chi2(pose: FloatArray, guess: FloatArray, sigmas: FloatArray) -> float:
    """``Σ ((pose − guess) / sigmas)²`` over x, y, θ (the angle wrapped): a consecutive match's distance from the
    odometry guess under the motion model's diagonal sigmas, χ² with 3 degrees of freedom when the odometry is
    right. (Not :func:`mapping.filter.closure_verification.odometry_chi2`, a closure's cycle with the chain.)"""
    d = np.asarray(pose, dtype=float).reshape(3) - np.asarray(guess, dtype=float).reshape(3)
    d[2] = float(wrap_angle(d[2]))
    return float(np.sum((d / np.asarray(sigmas, dtype=float).reshape(3)) ** 2))


class NodeStore:
    """Nodes, their scans and odometry edges, and the tour's posed scans; shared by all particles of one mapper."""

    def __init__(self, config: SemmapConfig) -> None:
        self.config = config
        self.nodes: list[Node] = []
        self.scans: list[NodeScan] = []
        self._refs: dict[int, ReferenceScan] = {}
        self._odometry: list[tuple[FloatArray, FloatArray]] = []  # node k: (relative pose from k-1, sigmas)
        self._sources: list[str] = []  # node k: how its edge was made (edge_source)
        # Per-scan registration to its node, for the trajectory export.
        self.scan_t: list[float] = []
        self.scan_node: list[int] = []
        self.scan_rel: list[FloatArray] = []
        self.scan_registered: list[bool] = []
        self._scan_points: list[FloatArray | None] = []
        self._registered_upto = 0
        # nodes.scan_odometry: each scan's laser-odometry pose in its node's frame (None: the node's own scan, or
        # scan_odometry off), read from the laser odometry's tracked poses.
        self.scan_lo_rel: list[FloatArray | None] = []
        odometry = ReversibleScanOdometry if config.nodes.scan_odometry_reverse else ScanOdometry
        self._scan_odometry = odometry(config) if config.nodes.scan_odometry else None  # the edge guess
        # Learned from the strict matches, only with nodes.register_learned_noise on.
        self.noise = OdometryNoise(config.nodes.register_learned_noise_min)
        self._lo_refusals = 0  # the laser odometry's refusals when the last node was added

    # -- nodes and odometry edges ------------------------------------------------------------
    def add_node(self, node: Node) -> None:
        self.nodes.append(node)
        self.scans.append(NodeScan(node.points))
        lo = None if self._scan_odometry is None else self._scan_odometry.add_node(node.id, node.points, node.odom)
        refused = self._lo_refusals_since_last_node()
        if node.id == 0:
            self._odometry.append((np.zeros(3), np.zeros(3)))
            self._sources.append("odometry")
            return
        prev = self.nodes[node.id - 1]
        guess = between(prev.odom, node.odom) if lo is None else lo
        rel, sigmas = guess, odometry_sigmas(guess, config=self.config.pose_graph)
        source = "odometry"
        nc = self.config.nodes
        # nodes.register_consecutive_on_refusal: with the laser odometry's guess, the node-to-node match only where
        # the laser odometry refused a scan's match since the previous node (the guess there holds a wheel step).
        gated = nc.register_consecutive_on_refusal and lo is not None and not refused
        verdict: dict[str, float] = {}
        if nc.register_min_fitness is not None:
            verdict["min_fitness"] = nc.register_min_fitness
        if nc.register_degenerate:
            verdict["min_conditioning"] = 0.0
        if nc.register_consecutive and gated and nc.register_on_refusal_match_sigmas:
            sigmas = self._gated_sigmas(prev.id, node.points, guess, sigmas, verdict)
        if nc.register_consecutive and not gated:
            res = self._register(prev.id, node.points, guess, max_shift=0.5, max_turn=0.25, verdict=verdict)
            source = "match" if res is None or self._strict(res) else "relaxed"
            if res is not None and source == "match" and nc.register_learned_noise != "off":
                self.noise.observe(res.pose, guess, sigmas)
                learned = nc.register_learned_noise == "all" and self.noise.scale() is not None
                if learned and not self._agrees_with_odometry(res.pose, guess, sigmas):
                    res = None  # a strict match the log's own (learned) odometry noise refutes: as a failed one
            if res is not None and source == "relaxed" and not self._checked(node, res.pose, guess, sigmas, verdict):
                res = None
            if res is None and nc.register_recovery == "correlative":
                res = self._recover(prev.id, node.points, guess)
                source = "recovered"
                if res is not None and not self._checked(node, res.pose, guess, sigmas, verdict):
                    res = None
            if res is None:
                source = "odometry"
            else:
                rel = res.pose
                cov = np.linalg.pinv(res.information)
                if nc.register_degenerate and res.conditioning < self.config.scan_match.min_conditioning:
                    rel, cov = fuse_with_prior(res.pose, without_weak_axis(res.information), guess, sigmas)
                sigmas = self._floored_sigmas(cov)
        self._odometry.append((rel, sigmas))
        self._sources.append(source)

    def _floored_sigmas(self, cov: FloatArray) -> FloatArray:
        """A consecutive match's sigmas: the square roots of its covariance's diagonal plus the odometry floors."""
        pg = self.config.pose_graph
        floor = np.array([pg.odom_trans_floor, pg.odom_trans_floor, pg.odom_rot_floor])
        return np.sqrt(np.clip(np.diag(cov), 0.0, None)) + floor

    def _gated_sigmas(
        self, prev: int, points: FloatArray, guess: FloatArray, sigmas: FloatArray, verdict: dict[str, float]
    ) -> FloatArray:
        """``nodes.register_on_refusal_match_sigmas``: the sigmas of an edge that ``register_consecutive_on_refusal``
        leaves to the laser odometry (its pose ``guess`` kept): those of the node-to-node match of the same two
        scans (its information plus the floors) when that match converges strictly, else ``sigmas`` (the motion
        model's). The motion model's sigmas describe wheel odometry over the step; the laser odometry's edge is at
        least as well registered as the node match of its two scans (it matched every scan between them), and with
        the motion model's sigmas on most edges the pose graph lets closures bend the chain (measured in the
        issue-18 notes)."""
        res = self._register(prev, points, guess, max_shift=0.5, max_turn=0.25, verdict=verdict)
        if res is None or not self._strict(res):
            return sigmas
        matched = self._floored_sigmas(np.linalg.pinv(res.information))
        if not self.config.nodes.register_on_refusal_sigma_gap:
            return matched
        # nodes.register_on_refusal_sigma_gap: plus the two estimates' gap on each axis (x, y in node k-1's frame,
        # θ wrapped): where the laser odometry and the node match disagree, one of them is off by about that much.
        gap = np.abs(np.asarray(res.pose, dtype=float) - np.asarray(guess, dtype=float))
        gap[2] = abs(float(wrap_angle(res.pose[2] - guess[2])))
        return matched + gap

    def _lo_refusals_since_last_node(self) -> int:
        """Scans whose laser-odometry match was refused outright (:attr:`ScanOdometry.refusals`) since the previous
        node was added, this node's own scan included; 0 without ``nodes.scan_odometry``."""
        if self._scan_odometry is None:
            return 0
        now = self._scan_odometry.refusals
        since, self._lo_refusals = now - self._lo_refusals, now
        return since

    def _strict(self, res: ScanMatchResult) -> bool:
        """Whether a converged consecutive match also passes the loop-closure verdict (scan_match's fitness and
        conditioning thresholds), not only a relaxed one."""
        sm = self.config.scan_match
        return res.fitness >= sm.min_fitness and res.conditioning >= sm.min_conditioning

    def _checked(
        self, node: Node, pose: FloatArray, guess: FloatArray, sigmas: FloatArray, verdict: dict[str, float]
    ) -> bool:
        """The checks a consecutive match accepted only by a relaxed verdict or the recovery must pass: the odometry
        χ² (``register_odometry_chi2``) and the triangle (``register_triangle_deg``)."""
        return self._agrees_with_odometry(pose, guess, sigmas) and self._agrees_with_triangle(node, pose, verdict)

    def triangle_gap(self, node: Node, pose: FloatArray, verdict: dict[str, float]) -> tuple[float, float] | None:
        """``node`` (being added) matched to node ``node.id - 2`` by ICP from its predecessor's edge composed with
        ``pose``, under ``verdict``: the gap (m, deg) between that match and the composition, ``None`` when there is
        no node k-2 or the match does not converge. The k-2 scan is prepared for this match only (the store keeps
        the newest reference alone)."""
        k = node.id
        if k < 2 or len(self.nodes[k - 2].points) < 3 or len(node.points) < self.config.scan_match.min_points:
            return None
        composed = compose(self._odometry[k - 1][0], pose)
        cfg = self.config.scan_match.model_copy(update={"correlative": "off", **verdict})
        ref = prepare_reference(self.nodes[k - 2].points, config=cfg)
        res = match_scans(ref, subsample(node.points, _REGISTER_POINTS), initial=composed, config=cfg)
        if not res.converged:
            return None
        d = between(composed, res.pose)
        return float(np.hypot(d[0], d[1])), float(np.degrees(abs(wrap_angle(d[2]))))

    def _agrees_with_triangle(self, node: Node, pose: FloatArray, verdict: dict[str, float]) -> bool:
        """``nodes.register_triangle_deg``: the match from node k-2 (:meth:`triangle_gap`) converges and lands within
        ``register_triangle_deg`` / ``register_triangle_m`` of the two edges composed; always true when off, and for
        node 1 (no node k-2). A match the k-2 scan cannot confirm is refused: on fr-clinic the wrong relaxed
        matches that turn the chain 4-8° are those whose k-2 match does not converge."""
        nc = self.config.nodes
        if nc.register_triangle_deg is None or node.id < 2:
            return True
        gap = self.triangle_gap(node, pose, verdict)
        return gap is not None and gap[0] <= nc.register_triangle_m and gap[1] <= nc.register_triangle_deg

    def _agrees_with_odometry(self, pose: FloatArray, guess: FloatArray, sigmas: FloatArray) -> bool:
        """``nodes.register_odometry_chi2``: a match's pose within the χ² bound of the odometry guess under the
        motion model's ``sigmas``, the heading's times ``register_odometry_heading_scale``, or with
        ``register_learned_noise`` the log's learned sigmas (:mod:`mapping.filter.odometry_noise`) once enough
        strict matches are in; always true when the bound is None."""
        nc = self.config.nodes
        if nc.register_odometry_chi2 is None:
            return True
        learned = self.noise.sigmas(sigmas) if nc.register_learned_noise != "off" else None
        scaled = learned if learned is not None else (
            np.asarray(sigmas, dtype=float) * np.array([1.0, 1.0, nc.register_odometry_heading_scale]))
        return guess_chi2(pose, guess, scaled) <= nc.register_odometry_chi2

    def edge_source(self, k: int) -> str:
        """How node ``k``'s odometry edge was made: ``"match"`` (the consecutive match passed the loop-closure
        verdict), ``"relaxed"`` (only ``register_min_fitness`` / ``register_degenerate``'s verdict),
        ``"recovered"`` (``register_recovery``'s search) or ``"odometry"`` (no match kept; node 0 too)."""
        return self._sources[k]

    def odometry_edge(self, k: int) -> tuple[FloatArray, FloatArray]:
        """Relative pose of node ``k`` in node ``k-1``'s frame and its sigmas."""
        return self._odometry[k]

    def reference(self, node: int) -> ReferenceScan:
        """Node ``node``'s scan prepared for matching (KD-tree, normals; the likelihood field once a correlative
        search builds it). Only the newest is held: a node is registered to its predecessor alone, and a recovery
        search's field is hundreds of MB on a long-range scan (fr-clinic), so keeping every node's grew without
        bound. With ``nodes.register_submap_nodes`` the reference is the node's local submap instead."""
        ref = self._refs.get(node)
        if ref is None:
            points, count = self.nodes[node].points, self.config.nodes.register_submap_nodes
            if count is not None:  # the last nodes' scans merged (mapping/filter/chain_submap.py)
                # Only the window's scans and edges: node_submap reads no further back (O(count) per node).
                window = range(max(0, node - count + 1), node + 1)
                points = node_submap(
                    [self.nodes[j].points for j in window], [self._odometry[j][0] for j in window],
                    len(window) - 1, count,
                )
            ref = prepare_reference(points, config=self.config.scan_match)
            self._refs = {node: ref}
        return ref

    @property
    def scan_odometry(self) -> ScanOdometry | None:
        """The laser odometry making the edge guesses (``nodes.scan_odometry``), ``None`` when off."""
        return self._scan_odometry

    @property
    def held_references(self) -> tuple[int, ...]:
        """The nodes whose prepared scan (:meth:`reference`) the store holds now."""
        return tuple(self._refs)

    def _register(
        self, node: int, points: FloatArray, guess: FloatArray, *, max_shift: float, max_turn: float,
        verdict: dict[str, float] | None = None,
    ) -> ScanMatchResult | None:
        """ICP of ``points`` to node ``node``'s scan; ``None`` unless converged close to the odometry guess.
        ``verdict``: scan_match thresholds replaced for this match (``min_fitness``, ``min_conditioning``)."""
        if len(points) < self.config.scan_match.min_points or len(self.nodes[node].points) < 3:
            return None
        cfg = self.config.scan_match.model_copy(update={"correlative": "off", **(verdict or {})})
        # Consecutive scans start from an odometry guess good to centimetres: a thinned scan suffices.
        res = match_scans(self.reference(node), subsample(points, _REGISTER_POINTS), initial=guess, config=cfg)
        if not res.converged:
            return None
        d = res.pose - guess
        if np.hypot(d[0], d[1]) > max_shift or abs(float(wrap_angle(d[2]))) > max_turn:
            return None
        return res

    def _recover(self, node: int, points: FloatArray, guess: FloatArray) -> ScanMatchResult | None:
        """A failed consecutive match searched again: correlative search over the recovery window around the
        odometry guess, then ICP (:func:`~mapping.filter.scan_matching.match_scans` with ``correlative="always"``);
        ``None`` unless that converges. For odometry that slipped beyond ICP's reach of the guess."""
        if len(points) < self.config.scan_match.min_points or len(self.nodes[node].points) < 3:
            return None
        nc = self.config.nodes
        cfg = self.config.scan_match.model_copy(update={
            "correlative": "always", "search_window_xy": nc.recovery_window_xy,
            "search_window_theta_deg": nc.recovery_window_theta_deg})  # fmt: skip
        res = match_scans(self.reference(node), subsample(points, _REGISTER_POINTS), initial=guess, config=cfg)
        return res if res.converged else None

    # -- every scan, for the trajectory export ----------------------------------------------
    def add_posed_scan(self, posed: PosedScan) -> None:
        """Keep a scan for the trajectory export; it is registered to its node's scan only when asked
        (:meth:`scan_relatives`), so the cost is paid once per export, not on the mapping path."""
        node = self.nodes[posed.node]
        guess = between(node.odom, posed.odom)
        own = posed.t == node.t
        lo_rel = None
        if self._scan_odometry is not None and not own:  # the scans before the next node, for its edge guess
            lo = self._scan_odometry
            tracked = lo.push(posed.points, posed.odom)
            last = lo.last_tracked
            if tracked is None and last is not None:  # skipped by the motion filter: the last tracked scan + wheels
                tracked = compose(last[0], between(last[1], np.asarray(posed.odom, dtype=float).reshape(3)))
            base = lo.node_pose(posed.node)
            if tracked is not None and base is not None:
                lo_rel = between(base, tracked)
        self.scan_lo_rel.append(lo_rel)
        self.scan_t.append(posed.t)
        self.scan_node.append(posed.node)
        if lo_rel is not None and self.config.nodes.export_scan_odometry:
            guess = lo_rel  # the registration starts from (and falls back to) the laser odometry
        self.scan_rel.append(np.zeros(3) if own else guess)
        self.scan_registered.append(own)
        self._scan_points.append(None if own else posed.points)

    def holds_scan_points(self, i: int) -> bool:
        """Whether in-between scan ``i``'s points are still held: not a node's own scan, and not yet registered
        by :meth:`scan_relatives` (which drops them)."""
        return self._scan_points[i] is not None

    def register_export_scan(self, i: int, guess: FloatArray | None = None) -> ScanMatchResult | None:
        """The export's registration of in-between scan ``i`` to its node's scan (:meth:`scan_relatives`' match),
        from ``guess`` (default: its stored guess, ``scan_rel[i]``); ``None`` unless it converges within
        0.3 m / 0.15 rad of the guess, or when the scan's points are no longer held. Changes nothing."""
        pts = self._scan_points[i]
        if pts is None:
            return None
        start = self.scan_rel[i] if guess is None else np.asarray(guess, dtype=float)
        return self._register(self.scan_node[i], pts, start, max_shift=_EXPORT_MAX_SHIFT, max_turn=_EXPORT_MAX_TURN)

    def scan_relatives(self) -> FloatArray:
        """``(n_scans, 3)``: each scan's pose in its node's frame, registered by ICP where it converges
        (odometry otherwise; ``scan_registered`` says which). Computed once per scan and kept."""
        for i in range(self._registered_upto, len(self.scan_t)):
            if self._scan_points[i] is None:
                continue
            res = self.register_export_scan(i)
            if res is not None:
                self.scan_rel[i] = res.pose
                self.scan_registered[i] = True
            self._scan_points[i] = None
        self._registered_upto = len(self.scan_t)
        return np.asarray(self.scan_rel).reshape(-1, 3)
