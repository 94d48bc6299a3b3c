"""Which loop closures are right? Every closure candidate of a real-log run, stage by stage, against the Radish
SLAM-corrected poses of the same log (issue 18).

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.closure_audit --log intel [--seed 0] [--particles 10]
        [--set topology.FIELD=VALUE ... --out PATH]

Maps the log as benchmarks/mapping/slam_relations.py does (the same bag, ``map_path``, 10 particles, a seed, the
``--set SECTION.FIELD=VALUE`` config overrides) and records through a mapper observer (:mod:`mapping.trace`; it changes no map)
every region match of a proposal round, with the two nodes and the relative pose it asserts
(:class:`~mapping.trace.MatchChecked`), and, from each particle's pose graph before and after the round, which
converged matches became constraints and which older constraints the round took out again. A closure (two nodes
and a relative pose; the matches are cached, so particles share them) goes through these stages:

* ``proposed``: scan-matched as a sampled edge, by source (spatial prior, covariance-grown radius, place
  recognition; :data:`~mapping.trace.ProposalSource`);
* ``converged``: the match's verdict accepted it (fitness, RMSE, conditioning);
* ``refused``: converged but never added to any particle (a verification: submaps, ``closure_chi2``, PCM, GNC);
* ``accepted``: a constraint of at least one particle; ``removed``: later taken out of at least one (PCM, GNC);
* ``held_by_ml``: a constraint of the ML particle at the end.

Truth: the corrected logs' FLASER poses (``$SEMMAP_DATA/radish_corrected_logs``, SOURCE.md) are matched to the raw
log's scans by identical ranges (their stamps are the raw stamps minus the log's start), and each node's true pose
is the nearest corrected scan's pose moved by the raw odometry between the two scans (a second or two of
odometry). A closure is **right** when the relative pose it asserts is within ``0.3 m`` and ``3°`` of the true
relative pose of its two nodes (and at the looser ``1 m`` / ``10°``, which tells near misses from other places).
MIT CSAIL and FR clinic have no corrected log: their truth is every scan's pose fitted to the relations file
(:func:`relations_truth`; the relations joining scans minutes apart are its revisits). Recall of proposal: revisit episodes (runs of nodes with a true position within 1 m of a node at least 30 s older)
reached by at least one proposed match between two nodes truly within 3 m and 30 s apart, by stage.

Appearance proposals (``place*`` sources) also record, per particle round that tried them, the asserted heading against
that particle's estimate and the chain its closures leave between the two nodes (``place_tries``;
:mod:`mapping.filter.place_heading`, the quantities of ``place_recognition.heading_sigma0_deg``).

Writes OUT.json (every candidate with its scores and stages, the tables) and OUT.md (default OUT:
benchmarks/results/closure_audit_LOG_sSEED).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from benchmarks.data import data_root
from benchmarks.cli import overrides_needing_out
from benchmarks.mapping.slam_relations import LOGS
from benchmarks.provenance import write_results
from mapping.config import ParticleConfig, SemmapConfig
from mapping.evaluation.relations import read_relations, relations_error
from mapping.events import ScanEvent
from mapping.filter.closure_verification import Closure, OdometryChain, odometry_chi2
from mapping.filter.particle import Particle
from mapping.filter.place_verification import is_appearance, passes, place_verifier
from mapping.filter.place_heading import ChainTravel, PlaceHeadingBound, closure_pairs
from mapping.filter.pose_graph import odometry_sigmas
from mapping.filter.region_matching import chain_relative
from mapping.geometry import between, compose, wrap_angle
from mapping.io.sources import open_events
from mapping.map_export import trajectory
from mapping.odometry import posed_scans
from mapping.pipeline import map_path
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import EdgesAccepted, EdgesProposed, MapperEvent, MapperObserver, MatchChecked

ROOT = Path(__file__).resolve().parents[2]
FloatArray = NDArray[np.float64]

CORRECTED = {"intel": "intel-corrected.log.gz", "aces": "aces-corrected.log.gz",
             "fr079": "freiburg-079-corrected.log.gz"}  # fmt: skip
RELATIONS_TRUTH = ("fr-clinic", "mit-csail")  # no corrected log: the truth is the poses the relations file fixes
THRESHOLDS = ((0.3, 3.0), (1.0, 10.0))  # (m, deg): right at the first; the second tells near misses from elsewhere
REVISIT_M, REVISIT_S, PLACE_M = 1.0, 30.0, 3.0
STAGES = ("proposed", "converged", "refused", "accepted", "removed", "held_by_ml")
SCORES = ("fitness", "rmse", "odometry_chi2", "odometry_disagreement_m", "odometry_disagreement_deg",
          "descriptor_distance")
HIGHER_IS_BETTER = {"fitness": True, "rmse": False, "odometry_chi2": False, "odometry_disagreement_m": False,
                    "odometry_disagreement_deg": False, "descriptor_distance": False}  # fmt: skip


# -- truth --------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CorrectedPoses:
    """The corrected log's scans on the raw log's clock: raw time ``t``, corrected base ``pose`` and the raw log's
    odometry ``odom`` at the same scan."""

    t: FloatArray
    pose: FloatArray
    odom: FloatArray

    def nearest(self, t: FloatArray) -> NDArray[np.int64]:
        """Index of the corrected scan nearest each raw time ``t``."""
        return nearest_index(self.t, np.asarray(t, dtype=float))

    def at(self, t: FloatArray, odom: FloatArray) -> FloatArray:
        """True poses of scans at raw times ``t`` with raw odometry ``odom`` ``(n, 3)``: the nearest corrected scan's
        pose composed with the odometry from it to the scan."""
        i = self.nearest(t)
        return compose(self.pose[i], between(self.odom[i], np.asarray(odom, dtype=float)))


def nearest_index(sorted_t: FloatArray, t: FloatArray) -> NDArray[np.int64]:
    """For each of ``t``, the index of the nearest value of the sorted ``sorted_t``."""
    i = np.clip(np.searchsorted(sorted_t, t), 1, len(sorted_t) - 1)
    return np.where(np.abs(sorted_t[i - 1] - t) <= np.abs(sorted_t[i] - t), i - 1, i)


def align(raw_t: FloatArray, raw_ranges: FloatArray, raw_odom: FloatArray, corr_t: FloatArray,
          corr_ranges: FloatArray, corr_pose: FloatArray, *, tolerance: float = 0.02, window: float = 0.05
          ) -> tuple[CorrectedPoses, dict]:  # type: ignore[type-arg]
    """Put the corrected scans on the raw clock: the offset is the median, over up to 25 corrected scans spread over
    the log, of (raw stamp − corrected stamp) of the raw scan with the same ranges; each corrected scan is then the
    raw scan within ``window`` s of its shifted stamp with the closest ranges, kept when they agree (mean |Δ| ≤
    ``tolerance`` m; no-return beams count as 0)."""
    if raw_ranges.shape[1] != corr_ranges.shape[1]:
        raise ValueError(f"beam counts differ: raw {raw_ranges.shape[1]}, corrected {corr_ranges.shape[1]}")
    sample = np.unique(np.linspace(0, len(corr_t) - 1, min(25, len(corr_t))).astype(int))
    offsets = []
    for k in sample:
        d = np.abs(raw_ranges - corr_ranges[k]).mean(axis=1)
        i = int(np.argmin(d))
        if d[i] <= tolerance:
            offsets.append(raw_t[i] - corr_t[k])
    if not offsets:
        raise ValueError("no corrected scan has the ranges of a raw scan: not the same log")
    offset = float(np.median(offsets))
    # Some raw scans are a millisecond apart and the corrected stamps have 6 digits: among the raw scans within
    # ``window`` s of the shifted stamp, the one with the same ranges.
    shifted = corr_t + offset
    lo, hi = np.searchsorted(raw_t, shifted - window), np.searchsorted(raw_t, shifted + window)
    j = nearest_index(raw_t, shifted)
    for k in range(len(corr_t)):
        if hi[k] > lo[k]:
            d = np.abs(raw_ranges[lo[k]:hi[k]] - corr_ranges[k]).mean(axis=1)
            j[k] = lo[k] + int(np.argmin(d))
    ok = np.abs(raw_ranges[j] - corr_ranges).mean(axis=1) <= tolerance
    truth = CorrectedPoses(t=raw_t[j[ok]], pose=corr_pose[ok], odom=raw_odom[j[ok]])
    return truth, {"offset_s": round(offset, 4), "corrected_scans": int(len(corr_t)), "matched": int(ok.sum())}


def _stamps_odometry(path: Path) -> tuple[FloatArray, FloatArray]:
    """Every scan's stamp and raw odometry pose (no ranges: FR clinic's scans differ in beam count)."""
    pairs = list(posed_scans(open_events(path)))
    return np.array([s.t for s, _ in pairs]), np.array([p for _, p in pairs])


def _scans(path: Path, **kw: object) -> tuple[FloatArray, FloatArray, FloatArray]:
    pairs = list(posed_scans(open_events(path, **kw)))  # type: ignore[arg-type]
    t = np.array([s.t for s, _ in pairs])
    ranges = np.array([np.nan_to_num(np.asarray(s.ranges, dtype=float), posinf=0.0, neginf=0.0) for s, _ in pairs])
    return t, ranges, np.array([p for _, p in pairs])


def load_truth(raw: Path, corrected: Path) -> tuple[CorrectedPoses, dict]:  # type: ignore[type-arg]
    """The corrected poses of ``corrected`` (read with ``pose_source="flaser"``) on ``raw``'s clock."""
    raw_t, raw_r, raw_o = _scans(raw)
    cor_t, cor_r, cor_p = _scans(corrected, pose_source="flaser")
    return align(raw_t, raw_r, raw_o, cor_t, cor_r, cor_p)


def relations_truth(raw: Path, relations: Path) -> tuple[CorrectedPoses, dict]:  # type: ignore[type-arg]
    """True poses of every scan of ``raw`` from a relations file alone (MIT CSAIL and FR clinic have no corrected log):
    :func:`fit_relations` on the raw log's scans."""
    t, odom = _stamps_odometry(raw)
    rel = read_relations(relations)
    return fit_relations(t, odom, rel.t1, rel.t2, rel.delta)


def fit_relations(t: FloatArray, odom: FloatArray, t1: FloatArray, t2: FloatArray, delta: FloatArray, *,
                  sigma_xy: float = 0.005, sigma_theta_deg: float = 0.2) -> tuple[CorrectedPoses, dict]:  # type: ignore[type-arg]
    """Poses of the scans at times ``t`` (raw odometry ``odom``) that the relations (``delta``: the pose at ``t2``
    in the frame at ``t1``, each stamp the nearest scan's) fix: a gtsam pose graph over all scans, the raw
    odometry between consecutive scans as loose constraints (2 cm + 10 % of the step, 1° + 10 % of the turn +
    0.05 rad/m), every relation as a tight one (``sigma_xy`` m, ``sigma_theta_deg``), scan 0 at its odometry pose.
    The relations fix the revisits; the odometry only fills the seconds between relation stamps. Returns the poses
    and the relations' residuals after the fit."""
    import gtsam

    i1, i2 = nearest_index(t, np.asarray(t1, dtype=float)), nearest_index(t, np.asarray(t2, dtype=float))
    graph, init = gtsam.NonlinearFactorGraph(), gtsam.Values()
    graph.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(*odom[0]), gtsam.noiseModel.Isotropic.Sigma(3, 1e-3)))
    for k, pose in enumerate(odom):
        init.insert(k, gtsam.Pose2(*pose))
    for k, d in enumerate(between(odom[:-1], odom[1:]), start=1):
        step = float(np.hypot(d[0], d[1]))
        sig = [0.02 + 0.1 * step, 0.02 + 0.1 * step, np.radians(1.0) + 0.1 * abs(float(d[2])) + 0.05 * step]
        graph.add(gtsam.BetweenFactorPose2(k - 1, k, gtsam.Pose2(*d), gtsam.noiseModel.Diagonal.Sigmas(sig)))
    tight = gtsam.noiseModel.Diagonal.Sigmas([sigma_xy, sigma_xy, np.radians(sigma_theta_deg)])
    for a, b, d in zip(i1.tolist(), i2.tolist(), np.asarray(delta, dtype=float)):
        graph.add(gtsam.BetweenFactorPose2(a, b, gtsam.Pose2(*d), tight))
    res = gtsam.LevenbergMarquardtOptimizer(graph, init).optimize()
    pose = np.array([[res.atPose2(k).x(), res.atPose2(k).y(), res.atPose2(k).theta()] for k in range(len(t))])
    err_m, err_deg = np.array([relative_error(between(pose[a], pose[b]), d) for a, b, d in zip(i1, i2, delta)]).T
    gap = max(float(np.abs(t[i1] - t1).max()), float(np.abs(t[i2] - t2).max()))
    info = {"relations": int(len(i1)), "stamp_gap_s": round(gap, 6), "residual_mean_m": round(float(err_m.mean()), 4),
            "residual_max_m": round(float(err_m.max()), 4), "residual_max_deg": round(float(err_deg.max()), 3)}
    return CorrectedPoses(t=t, pose=pose, odom=odom), info


def relative_error(measured: FloatArray, truth: FloatArray) -> tuple[float, float]:
    """Translation (m) and rotation (deg) of ``truth⁻¹ · measured`` for relative poses (x, y, θ)."""
    e = between(np.asarray(truth, dtype=float), np.asarray(measured, dtype=float))
    return float(np.hypot(e[0], e[1])), float(abs(np.degrees(np.arctan2(np.sin(e[2]), np.cos(e[2])))))


def is_right(err_m: float, err_deg: float, threshold: tuple[float, float]) -> bool:
    return err_m <= threshold[0] and err_deg <= threshold[1]


def revisit_episodes(t: FloatArray, xy: FloatArray, *, near: float = REVISIT_M, apart: float = REVISIT_S,
                     gap: int = 2) -> list[tuple[int, int]]:
    """Runs ``(first, last)`` of nodes that have a true position within ``near`` of a node at least ``apart``
    seconds older; runs closer than ``gap`` nodes join."""
    d2 = ((xy[:, None, :] - xy[None, :, :]) ** 2).sum(axis=2)
    older = (t[:, None] - t[None, :]) >= apart
    revisit = np.flatnonzero(((d2 <= near * near) & older).any(axis=1))
    runs: list[tuple[int, int]] = []
    for n in revisit.tolist():
        if runs and n - runs[-1][1] <= gap:
            runs[-1] = (runs[-1][0], n)
        else:
            runs.append((n, n))
    return runs


# -- the observer -------------------------------------------------------------------------------------------------------
Key = tuple[int, int, tuple[float, float, float]]


def closure_key(a: int, b: int, pose: Iterable[float]) -> Key:
    x, y, th = (round(float(v), 9) for v in pose)
    return (int(a), int(b), (x, y, th))


def constraint_keys(p: Particle) -> set[Key]:
    return {closure_key(*r.keys, r.measurement) for r in p.poses.factors if r.kind == "constraint"}


@dataclass
class Candidate:
    """One distinct match: nodes, asserted pose, the match's scores, and in how many particle rounds it reached
    each stage."""

    ref_node: int
    cur_node: int
    pose: tuple[float, float, float]
    proposal: str
    source: str
    converged: bool
    reason: str
    fitness: float
    rmse: float
    descriptor_distance: float | None
    tried: int = 0
    accepted: int = 0
    refused: int = 0
    removed: int = 0
    held_by_ml: bool = False
    held_by: int = 0
    truth: dict[str, float] = field(default_factory=dict)
    scores: dict[str, float] = field(default_factory=dict)
    bend: dict[str, float] = field(default_factory=dict)  # ClosureLog._bend: the particle's clouds against the chain
    # ClosureLog._estimate: the asserted pose against the matching particle's estimate of the two nodes (least and
    # largest over the particles that tried it: metres, degrees)
    estimate: dict[str, float] = field(default_factory=dict)
    # ClosureLog._place_verdict: a converged appearance match's submap verdict when first seen (place_verifier on the
    # node store as it was then), with place_verification.passes's answer; empty for the spatial prior's matches
    place: dict[str, float] = field(default_factory=dict)
    # the matching particle's newest node joined by one of its closures when the match was first seen (-1: none);
    # score() turns it into the path since that closure (scores["path_since_closure_m"])
    last_closed_node: int = -1
    held_at_finish: bool = False  # a constraint of the ML particle at the start of the finish round
    # ClosureLog._place_try, appearance proposals only: per particle round that matched it, the asserted heading
    # against that particle's estimate and the chain's path / turn its closures leave between the two nodes (since
    # its last closure, on a revisit; mapping.filter.place_heading)
    place_tries: list[dict[str, float]] = field(default_factory=list)


class ClosureLog:
    """Every region match and what each particle's round did with it. ``mapper`` is set before the first proposal
    round (the progress callback of the first node)."""

    def __init__(self) -> None:
        self.mapper: SemanticGraphMapper | None = None
        self.candidates: dict[Key, Candidate] = {}
        self.unexplained_new = 0  # constraints a round added that none of its converged matches asserts
        self._before: dict[int, set[Key]] = {}
        self._round: dict[int, list[Key]] = {}
        self._place_verifier = None  # place_recognition.submap_fitness's verifier, on the first appearance match
        self.at_finish: set[Key] | None = None  # the ML particle's constraints at the start of the finish round
        self._travel = ChainTravel()

    def __call__(self, ev: MapperEvent) -> None:
        if isinstance(ev, EdgesProposed):
            assert self.mapper is not None, "the mapper is set before the first round"
            if ev.at_finish and self.at_finish is None:
                self.at_finish = constraint_keys(self.mapper.ml_particle())
            self._before[ev.particle] = constraint_keys(self.mapper.particles[ev.particle])
            self._round[ev.particle] = []
        elif isinstance(ev, MatchChecked):
            key = closure_key(ev.ref_node, ev.cur_node, ev.pose)
            c = self.candidates.get(key)
            if c is None:
                c = self.candidates[key] = Candidate(
                    ev.ref_node, ev.cur_node, ev.pose, ev.proposal, ev.source, ev.converged, ev.reason, ev.fitness,
                    ev.rmse, ev.descriptor_distance)  # fmt: skip
                c.bend = self._bend(ev)
                c.last_closed_node = self._last_closed(ev.particle)
                if ev.proposal == "edge" and ev.converged and is_appearance(ev.source):
                    c.place = self._place_verdict(ev)
            self._estimate(c, ev)
            if ev.source.startswith("place"):
                self._place_try(c, ev)
            c.tried += 1
            if ev.proposal == "edge" and ev.converged:
                self._round[ev.particle].append(key)
        elif isinstance(ev, EdgesAccepted):
            assert self.mapper is not None
            after = constraint_keys(self.mapper.particles[ev.particle])
            before = self._before.pop(ev.particle)
            new, gone = after - before, before - after
            for key in self._round.pop(ev.particle):
                c = self.candidates[key]
                if key in new:
                    c.accepted += 1
                else:
                    c.refused += 1
            for key in gone:
                if key in self.candidates:
                    self.candidates[key].removed += 1
            self.unexplained_new += len(new - set(self.candidates))

    def _estimate(self, c: Candidate, ev: MatchChecked) -> None:
        """The asserted relative pose against the matching particle's estimate of the two nodes before the round
        (what the particle's map already says): the least and largest disagreement over the particles that tried it."""
        assert self.mapper is not None
        est = self.mapper.particles[ev.particle].est
        dm, ddeg = relative_error(np.array(ev.pose), between(est[ev.ref_node], est[ev.cur_node]))
        e = c.estimate
        for unit, v, digits in (("m", dm, 3), ("deg", ddeg, 2)):
            e[f"min_{unit}"] = round(min(e.get(f"min_{unit}", v), v), digits)
            e[f"max_{unit}"] = round(max(e.get(f"max_{unit}", v), v), digits)

    def _last_closed(self, particle: int) -> int:
        """The newest node joined by one of the particle's closures (-1 when it has none)."""
        assert self.mapper is not None
        return max((max(k[0], k[1]) for k in constraint_keys(self.mapper.particles[particle])), default=-1)

    def _place_verdict(self, ev: MatchChecked) -> dict[str, float]:
        """The submap verdict of a converged appearance match as the run computes it (``place_verifier`` on the
        mapper's node store as it is at the match; an appearance proposal's window is ``search_window.xy_max``): score,
        chain, peak, second peak and their ratio, conflicts, the turned score, and whether
        :func:`~mapping.filter.place_verification.passes` lets it through. Empty without
        ``place_recognition.submap_fitness``."""
        assert self.mapper is not None
        cfg = self.mapper.config
        if cfg.place_recognition.submap_fitness is None:
            return {}
        if self._place_verifier is None:
            self._place_verifier = place_verifier(cfg, self.mapper.evidence.store)
        v = self._place_verifier.verify(ev.ref_node, ev.cur_node, np.array(ev.pose), cfg.search_window.xy_max)
        return {"score": round(v.score, 3), "chain": v.chain, "peak": round(v.peak, 3), "second": round(v.second, 3),
                "ambiguity": round(v.second / v.peak, 3) if v.peak > 0 else 1.0, "conflict": round(v.conflict, 3),
                "node_conflict": round(v.node_conflict, 3), "turned": round(v.turned, 3),
                "passes": float(passes(v, cfg))}  # fmt: skip

    def _place_try(self, c: Candidate, ev: MatchChecked) -> None:
        """An appearance match against the matching particle before the round
        (:class:`~mapping.filter.place_heading.PlaceHeadingBound`'s verdict, the bound left out): the asserted
        heading's gap to the particle's estimate, the chain's path and turn left between the two nodes through the
        particle's graph (``ChainTravel.through``) and how many closures the particle holds."""
        assert self.mapper is not None
        p = self.mapper.particles[ev.particle]
        store = self.mapper.evidence.store
        self._travel.catch_up(len(self.mapper.nodes), lambda k: store.odometry_edge(k)[0])
        pairs = closure_pairs(p)
        v = PlaceHeadingBound(0.0, 0.0, 0.0, 1.0).verdict(p.est, pairs, self._travel, ev.ref_node, ev.cur_node,
                                                          ev.pose[2])  # fmt: skip
        c.place_tries.append({"particle": ev.particle, "converged": int(ev.converged), "gap_deg": round(v.gap_deg, 2),
                              "graph_path_m": round(v.path_m, 2), "graph_turn_deg": round(v.turn_deg, 1),
                              "closures": len(pairs)})

    def _bend(self, ev: MatchChecked) -> dict[str, float]:
        """How far the matching particle's estimate bends the two region clouds of a match, when first seen: the
        largest difference (metres, degrees) between a cloud node's pose relative to the cloud's frame node in the
        estimate and along the registered odometry chain (``region_match.chain_cloud``'s poses), over the
        ``region_match.scan_nodes`` members nearest the frame node."""
        assert self.mapper is not None
        p = self.mapper.particles[ev.particle]
        store, cfg = self.mapper.evidence.store, self.mapper.config.region_match
        out = {"cloud_bend_m": 0.0, "cloud_bend_deg": 0.0}
        for region, frame in ((ev.region, ev.cur_node), (ev.other, ev.ref_node)):
            members = list(p.topology.members[region])
            d = ((p.est[members, :2] - p.est[frame, :2]) ** 2).sum(axis=1)
            use = [members[int(i)] for i in np.argsort(d, kind="stable")[: cfg.scan_nodes]]
            if frame not in use:
                continue
            own = between(p.est[frame], p.est[use])
            chain = chain_relative(store, frame, use, p.est, cfg.chain_gap)
            out["cloud_bend_m"] = max(out["cloud_bend_m"], float(np.hypot(*(own[:, :2] - chain[:, :2]).T).max()))
            turn = np.degrees(np.abs(wrap_angle(own[:, 2] - chain[:, 2])))
            out["cloud_bend_deg"] = max(out["cloud_bend_deg"], float(turn.max()))
        return {k: round(v, 3) for k, v in out.items()}

    def finish(self, mapper: SemanticGraphMapper) -> None:
        ml = constraint_keys(mapper.ml_particle())
        held = [constraint_keys(p) for p in mapper.particles]
        for key, c in self.candidates.items():
            c.held_by_ml = key in ml
            c.held_by = sum(key in h for h in held)
            c.held_at_finish = self.at_finish is not None and key in self.at_finish


def stages_of(c: Candidate) -> list[str]:
    """The stages a closure reached (``proposed`` for every edge match; adjacent matches are not closures)."""
    if c.proposal != "edge":
        return []
    out = ["proposed"]
    if c.converged:
        out.append("converged")
        if c.accepted == 0:
            out.append("refused")
    if c.accepted:
        out.append("accepted")
    if c.removed:
        out.append("removed")
    if c.held_by_ml:
        out.append("held_by_ml")
    return out


def score(log: ClosureLog, mapper: SemanticGraphMapper, truth: CorrectedPoses) -> FloatArray:
    """Fill each candidate's truth (error against the corrected relative pose, true distance and time apart) and
    its odometry scores (the verifier's dead-reckoned chain, the motion model's sigmas × the configured scale, the
    closure's covariance taken as the constraint floor; its heading against the chain's, the chain's path, the chain's
    heading sigma, the registered edges' own heading sigma summed along it and how many of them fell back to raw
    odometry). Returns the nodes' true poses."""
    nodes = mapper.nodes
    gt = truth.at(np.array([n.t for n in nodes]), np.array([n.odom for n in nodes]))
    cfg = mapper.config
    chain = OdometryChain(config=cfg.pose_graph, sigma_scale=cfg.closures.odometry_sigma_scale)
    steps = [np.zeros(3)]
    var_theta = [0.0]  # the registered edges' own heading variance (ICP + floor; the motion model's when it failed)
    fallback = [0]  # edges whose registration failed (the raw odometry's step, the motion model's sigmas)
    while len(chain) < len(nodes):
        rel, sigmas = mapper.evidence.store.odometry_edge(len(chain))
        chain.append(rel)
        steps.append(np.asarray(rel, dtype=float))
        var_theta.append(float(sigmas[2]) ** 2)
        fallback.append(int(np.allclose(sigmas, odometry_sigmas(rel, config=cfg.pose_graph))))
    path = np.concatenate([[0.0], np.cumsum(np.hypot(*np.array(steps)[1:, :2].T))])
    cum_var, cum_fallback = np.cumsum(var_theta), np.cumsum(fallback)
    m = cfg.region_match
    floor = np.diag([m.sigma_xy**2, m.sigma_xy**2, m.sigma_theta**2])
    for c in log.candidates.values():
        a, b = c.ref_node, c.cur_node
        err_m, err_deg = relative_error(np.array(c.pose), between(gt[a], gt[b]))
        c.truth = {"error_m": round(err_m, 4), "error_deg": round(err_deg, 3),
                   "distance_m": round(float(np.hypot(*(gt[a, :2] - gt[b, :2]))), 3),
                   "seconds_apart": round(abs(nodes[b].t - nodes[a].t), 1)}  # fmt: skip
        pose = np.array(c.pose)
        dr, dr_cov = chain.relative(a, b)
        dis_m, dis_deg = relative_error(pose, dr)
        lo, hi = min(a, b), max(a, b)
        c.scores = {"fitness": c.fitness, "rmse": c.rmse,
                    "odometry_chi2": round(odometry_chi2(chain, Closure(a, b, pose, floor)), 3),
                    "odometry_disagreement_m": round(dis_m, 3), "odometry_disagreement_deg": round(dis_deg, 2),
                    "path_m": round(float(abs(path[b] - path[a])), 2),
                    "chain_sigma_theta_deg": round(float(np.degrees(np.sqrt(dr_cov[2, 2]))), 3),
                    "registered_sigma_theta_deg": round(float(np.degrees(np.sqrt(cum_var[hi] - cum_var[lo]))), 3),
                    "unregistered_edges": int(cum_fallback[hi] - cum_fallback[lo])}  # fmt: skip
        if c.descriptor_distance is not None:
            c.scores["descriptor_distance"] = c.descriptor_distance
        if c.last_closed_node >= 0:
            c.scores["path_since_closure_m"] = round(float(max(path[c.cur_node], path[c.ref_node])
                                                           - path[c.last_closed_node]), 2)
    return gt


def chain_poses(mapper: SemanticGraphMapper) -> FloatArray:
    """The nodes dead-reckoned along the registered odometry edges (the mapper's shared chain), from node 0."""
    poses = [np.zeros(3)]
    for k in range(1, len(mapper.nodes)):
        poses.append(compose(poses[-1], np.asarray(mapper.evidence.store.odometry_edge(k)[0], dtype=float)))
    return np.array(poses)


# -- tables -------------------------------------------------------------------------------------------------------------
def right(c: Candidate, threshold: tuple[float, float]) -> bool:
    return is_right(c.truth["error_m"], c.truth["error_deg"], threshold)


def stage_table(cands: list[Candidate]) -> list[dict]:  # type: ignore[type-arg]
    rows = []
    for stage in STAGES:
        at = [c for c in cands if stage in stages_of(c)]
        row: dict[str, object] = {"stage": stage, "n": len(at)}
        for th in THRESHOLDS:
            n_right = sum(right(c, th) for c in at)
            row[f"right_{th[0]:g}m"] = n_right
            row[f"wrong_{th[0]:g}m"] = len(at) - n_right
        rows.append(row)
    return rows


def best_threshold(values: list[float], is_ok: list[bool], higher_is_better: bool) -> dict[str, float] | None:
    """The cut on one score that keeps the most right closures minus wrong ones (shares; Youden's J)."""
    v = np.array(values, dtype=float)
    ok = np.array(is_ok, dtype=bool)
    if ok.all() or not ok.any():
        return None
    best: dict[str, float] | None = None
    for cut in np.unique(v):
        keep = v >= cut if higher_is_better else v <= cut
        j = keep[ok].mean() - keep[~ok].mean()
        if best is None or j > best["j"]:
            best = {"cut": float(cut), "j": round(float(j), 3), "right_kept": int(keep[ok].sum()),
                    "wrong_kept": int(keep[~ok].sum())}  # fmt: skip
    return best


def score_table(cands: list[Candidate]) -> list[dict]:  # type: ignore[type-arg]
    """Quantiles (10/50/90 %) of each score for right and wrong converged closures, and the best single cut."""
    conv = [c for c in cands if c.proposal == "edge" and c.converged]
    rows = []
    for name in SCORES:
        have = [c for c in conv if name in c.scores]
        if not have:
            continue
        ok = [right(c, THRESHOLDS[0]) for c in have]
        vals = [float(c.scores[name]) for c in have]
        row: dict[str, object] = {"score": name, "n": len(have)}
        for label, pick in (("right", True), ("wrong", False)):
            sel = [v for v, o in zip(vals, ok) if o == pick]
            row[label] = [round(float(q), 3) for q in np.quantile(sel, [0.1, 0.5, 0.9])] if sel else None
        row["best_cut"] = best_threshold(vals, ok, HIGHER_IS_BETTER[name])
        rows.append(row)
    return rows


def recall_table(log: ClosureLog, nodes_t: FloatArray, gt: FloatArray) -> dict[str, object]:
    """Revisit episodes reached by a closure between two nodes truly within ``PLACE_M`` and ``REVISIT_S`` apart:
    proposed at all, and right (0.3 m / 3°) at each later stage."""
    episodes = revisit_episodes(nodes_t, gt[:, :2])
    edge = [c for c in log.candidates.values() if c.proposal == "edge"]
    revisit = [c for c in edge if c.truth["distance_m"] <= PLACE_M and c.truth["seconds_apart"] >= REVISIT_S]
    out: dict[str, object] = {"episodes": len(episodes), "episode_nodes": int(sum(b - a + 1 for a, b in episodes))}
    for stage in ("proposed", "converged", "accepted", "held_by_ml"):
        pick = [c for c in revisit if stage in stages_of(c) and (stage == "proposed" or right(c, THRESHOLDS[0]))]
        ends = np.array(sorted({n for c in pick for n in (c.ref_node, c.cur_node)}), dtype=int)
        reached = sum(bool(((ends >= a - 2) & (ends <= b + 2)).any()) for a, b in episodes) if len(ends) else 0
        out[stage] = reached
    return out


def by_source(cands: list[Candidate]) -> dict[str, list[dict]]:  # type: ignore[type-arg]
    sources = sorted({c.source for c in cands if c.proposal == "edge"})
    return {s: stage_table([c for c in cands if c.source == s]) for s in sources}


def refusals(cands: list[Candidate]) -> dict[str, dict[str, int]]:
    """Why right (0.3 m / 3°) and wrong edge matches did not converge: the verdict's reasons by kind."""
    out: dict[str, dict[str, int]] = {"right": {}, "wrong": {}}
    for c in cands:
        if c.proposal != "edge" or c.converged:
            continue
        side = out["right" if right(c, THRESHOLDS[0]) else "wrong"]
        for r in (c.reason or "unstated").split(";"):
            kind = " ".join("".join(ch for ch in r.strip() if not (ch.isdigit() or ch == ".")).split())
            side[kind] = side.get(kind, 0) + 1
    return out


def accepted_table(cands: list[Candidate]) -> list[dict]:  # type: ignore[type-arg]
    """Every edge closure some particle accepted, by its newer node: truth, source, who held it, and the scores of
    each test (scan match, the chain's χ² and heading gap, path, the appearance submap verdict)."""
    rows = []
    for c in sorted((c for c in cands if c.proposal == "edge" and c.accepted), key=lambda c: (max(c.ref_node, c.cur_node), c.ref_node)):
        rows.append({"ref": c.ref_node, "cur": c.cur_node, "source": c.source, "right": right(c, THRESHOLDS[0]),
                     "error_m": c.truth["error_m"], "error_deg": c.truth["error_deg"],
                     "apart_m": c.truth["distance_m"], "apart_s": c.truth["seconds_apart"],
                     "accepted": c.accepted, "removed": c.removed, "held_by": c.held_by, "held_by_ml": c.held_by_ml,
                     "held_at_finish": c.held_at_finish, "fitness": round(c.fitness, 3),
                     "chi2": c.scores.get("odometry_chi2"), "gap_deg": c.scores.get("odometry_disagreement_deg"),
                     "path_m": c.scores.get("path_m"), "since_m": c.scores.get("path_since_closure_m"),
                     "estimate_deg": c.estimate.get("max_deg"), "place": c.place})  # fmt: skip
    return rows


def markdown(summary: dict) -> str:  # type: ignore[type-arg]
    th = [f"{m:g}m" for m, _ in THRESHOLDS]
    lines = [
        f"# Closure audit: {summary['log']}, seed {summary['seed']}, {summary['particles']} particles"
        + (f" ({' '.join(summary['settings'])})" if summary["settings"] else " (defaults)"),
        "",
        f"Right = within {THRESHOLDS[0][0]} m / {THRESHOLDS[0][1]:g}° of the corrected log's relative pose "
        f"({THRESHOLDS[1][0]:g} m / {THRESHOLDS[1][1]:g}° in brackets). Distinct closures (node pair and pose). "
        f"Kümmerle error of this run: {summary['relations_m']} m. Truth: {summary['truth']}.",
        "",
        "| stage | closures | right | wrong |",
        "|---|---|---|---|",
    ]
    for r in summary["stages"]:
        lines.append(f"| {r['stage']} | {r['n']} | {r[f'right_{th[0]}']} ({r[f'right_{th[1]}']}) "
                     f"| {r[f'wrong_{th[0]}']} ({r[f'wrong_{th[1]}']}) |")
    lines += ["", "By source (right / wrong at 0.3 m, per stage):", "",
              "| source | " + " | ".join(STAGES) + " |", "|---|" + "---|" * len(STAGES)]
    for s, rows in summary["by_source"].items():
        lines.append(f"| {s} | " + " | ".join(f"{r[f'right_{th[0]}']} / {r[f'wrong_{th[0]}']}" for r in rows) + " |")
    lines += ["", "Scores of converged closures (10 / 50 / 90 % quantiles), and the single cut with the largest "
              "right-kept minus wrong-kept share:", "",
              "| score | n | right | wrong | best cut (right kept, wrong kept) |", "|---|---|---|---|---|"]
    for r in summary["scores"]:
        b = r["best_cut"]
        cut = "–" if b is None else f"{'≥' if HIGHER_IS_BETTER[r['score']] else '≤'} {b['cut']:.3g} ({b['right_kept']}, {b['wrong_kept']})"
        lines.append(f"| {r['score']} | {r['n']} | {r['right']} | {r['wrong']} | {cut} |")
    rec = summary["recall"]
    lines += ["", f"Revisit episodes (true position within {REVISIT_M:g} m of a node ≥ {REVISIT_S:g} s older): "
              f"{rec['episodes']} ({rec['episode_nodes']} nodes); reached by a proposal between nodes truly within "
              f"{PLACE_M:g} m: {rec['proposed']}; by a right converged closure: {rec['converged']}; right accepted: "
              f"{rec['accepted']}; right held by the ML particle: {rec['held_by_ml']}.",
              "", f"Scan-match refusals by reason: right {summary['refusals']['right']}; "
              f"wrong {summary['refusals']['wrong']}."]
    lines += ["", "Accepted closures (any particle; ML = held by the ML particle at the end / at the start of the finish "
              "round; gap = heading against the registered chain; since = path since the particle's last closure; "
              "place: the appearance submap verdict chain / second÷peak / score, pass):", "",
              "| ref ← cur | source | right | error m / ° | truly apart m, s | held by (ML end/finish) | fitness | χ² | gap ° "
              "| path m | since m | place |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in summary.get("accepted", []):
        pl = r["place"]
        place = f"{pl['chain']} / {pl['ambiguity']} / {pl['score']}, {'pass' if pl['passes'] else 'fail'}" if pl else "–"
        lines.append(f"| {r['ref']} ← {r['cur']} | {r['source']} | {'yes' if r['right'] else '**no**'} "
                     f"| {r['error_m']} / {r['error_deg']} | {r['apart_m']}, {r['apart_s']} "
                     f"| {r['held_by']} ({'y' if r['held_by_ml'] else 'n'}/{'y' if r['held_at_finish'] else 'n'}) "
                     f"| {r['fitness']} | {r['chi2']} | {r['gap_deg']} | {r['path_m']} | {r['since_m']} | {place} |")
    return "\n".join(lines) + "\n"


def audit(log_name: str, *, seed: int, particles: int, overrides: dict[str, object],
          extra: Sequence[ClosureLog | MapperObserver] = ()) -> tuple[dict, list[Candidate]]:  # type: ignore[type-arg]
    """Map the log with :class:`ClosureLog` (and the ``extra`` observers; each one's ``mapper`` attribute, when it has
    one, is set with the log's) and score every candidate; returns the summary and the candidates."""
    base = data_root()
    raw = base / "carmen_slam_benchmark" / LOGS[log_name]
    relations = base / "carmen_slam_benchmark" / "relations" / f"{log_name}.relations"
    if log_name in CORRECTED:
        truth, truth_info = load_truth(raw, base / "radish_corrected_logs" / CORRECTED[log_name])
    else:  # no corrected log (RELATIONS_TRUTH): the poses the relations fix
        truth, truth_info = relations_truth(raw, relations)
    cfg = SemmapConfig(particles=ParticleConfig(count=particles, seed=seed)).with_overrides(overrides)
    log = ClosureLog()

    def progress(mapper: SemanticGraphMapper) -> None:
        for obs in (log, *extra):
            if hasattr(obs, "mapper"):
                obs.mapper = mapper

    t0 = time.perf_counter()
    mapper, _ = map_path(raw, config=cfg, observers=[log, *extra], progress=progress)
    seconds = time.perf_counter() - t0
    log.finish(mapper)
    gt = score(log, mapper, truth)
    rel = relations_error(trajectory(mapper), read_relations(relations))
    cands = list(log.candidates.values())
    node_t = np.array([n.t for n in mapper.nodes])
    summary = {
        "log": log_name, "seed": seed, "particles": particles, "settings": [f"{k}={v}" for k, v in overrides.items()],
        "nodes": len(mapper.nodes), "seconds": round(seconds, 1), "truth": truth_info,
        "truth_max_gap_s": round(float(np.max(np.abs(truth.t[truth.nearest(node_t)] - node_t))), 2),
        "relations_m": round(rel.translation_m.mean, 4), "relations_deg": round(rel.rotation_deg.mean, 3),
        "unexplained_new": log.unexplained_new,
        "stages": stage_table(cands), "by_source": by_source(cands), "scores": score_table(cands),
        "recall": recall_table(log, node_t, gt), "refusals": refusals(cands), "accepted": accepted_table(cands),
        "node_t": node_t.round(3).tolist(), "node_truth": gt.round(4).tolist(),
        "node_ml": mapper.ml_particle().est.round(4).tolist(), "node_chain": chain_poses(mapper).round(4).tolist(),
    }  # fmt: skip
    return summary, cands


def audit_parser(doc: str | None) -> argparse.ArgumentParser:
    """The arguments every audit built on :func:`audit` takes: the log, the seed, the particle count and the config
    overrides (``--out`` is each audit's own)."""
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--log", required=True, choices=sorted(CORRECTED) + list(RELATIONS_TRUTH))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="a config override (repeatable; needs --out)")
    return ap


def main() -> None:
    ap = audit_parser(__doc__)
    ap.add_argument("--out", default=None, help="OUT.json / OUT.md (default benchmarks/results/closure_audit_LOG_sSEED)")
    args = ap.parse_args()
    overrides = overrides_needing_out(args.set, out_given=args.out is not None)
    if args.log in CORRECTED and not (data_root() / "radish_corrected_logs").is_dir():
        sys.exit(f"real data not found at {data_root()}: set SEMMAP_DATA")
    out = Path(args.out or ROOT / "benchmarks" / "results" / f"closure_audit_{args.log}_s{args.seed}")
    summary, cands = audit(args.log, seed=args.seed, particles=args.particles, overrides=overrides)
    summary["settings"] = args.set
    write_results(out.with_suffix(".json"), {**summary, "candidates": [asdict(c) for c in cands]}, indent=None)
    text = markdown(summary)
    write_results(out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
