"""Step 1b of Algorithm 1, its second part: a sampled region edge is kept when the two regions' scans match
(ICRA 2014 §IV-A.2), as a constraint of the particle's pose graph; then the metric update (step 2) and, beyond
the paper and opt-in, the consistency checks that take a wrong closure back out.

* The scan match: R_i's cloud against R_j's (:meth:`~mapping.filter.region_matching.RegionMatcher.match_regions_many`,
  one batch per round, the verdict of :func:`mapping.filter.match_workers.judge`); a converged match becomes a
  between-factor with :func:`edge_information`.
* ``closures.odometry_chi2``: a converged match must agree with dead reckoning between its two nodes
  (:func:`~mapping.filter.closure_verification.odometry_refuted`).
* ``closures.heading_sigma0_deg``: a converged match's heading must agree with the registered odometry chain's
  between its two nodes, within a bound that grows with the chain's path (:mod:`mapping.filter.heading_check`).
* ``place_recognition.heading_sigma0_deg``: a converged appearance match's heading must agree with the particle's
  estimate between its two nodes, within a bound that grows with the path and turn of chain the particle's closures
  leave between them (since its last closure, on a revisit; :mod:`mapping.filter.place_heading`).
* ``closures.submap_fitness``: a converged match must also pass the submap tests (score, chain of agreeing
  scans, ambiguity; :mod:`mapping.filter.closure_submaps`) before it becomes a constraint.
* ``closures.finish_graph_chi2``: in the finish round, a converged match must agree with the particle's pose graph
  before the round (:mod:`mapping.filter.finish_consistency`).
* ``closures.residual_chi2``: the just-added closures the re-solved graph disagrees with leave it (:func:`consistent`).
* ``closures.pcm_chi2``: pairwise consistency over all of the particle's closures
  (:mod:`mapping.filter.closure_verification`); with ``closures.pcm_pair_nodes`` over short chain stretches only
  (:mod:`mapping.filter.local_pcm`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from mapping.config import RegionMatchConfig, SemmapConfig
from mapping.filter import robust_backend
from mapping.filter.closure_readmission import revisit_choice
from mapping.filter.closure_submaps import SubmapVerdict, SubmapVerifier, ambiguous_pairs
from mapping.filter.closure_verification import Closure, ClosureVerifier, OdometryChain, odometry_refuted
from mapping.filter.edges import EdgeRound
from mapping.filter.finish_consistency import graph_refuted
from mapping.filter.heading_check import HeadingCheck, HeadingVerdict
from mapping.filter.local_pcm import LocalClosureVerifier
from mapping.filter.metric import update_after_closures
from mapping.filter.particle import Particle
from mapping.filter.place_fallback import failed_displacing, spatial_request
from mapping.filter.place_heading import ChainTravel, PlaceHeadingBound, closure_pairs
from mapping.filter.place_verification import is_appearance, place_verifier, refused_places
from mapping.filter.pose_graph import FactorRecord, calibrated_sigmas
from mapping.filter.region_matching import MatchRequest, RegionMatch
from mapping.filter.shared_evidence import SharedEvidence
from mapping.filter.spatial_ambiguity import ambiguous_spatial
from mapping.geometry import compose
from mapping.trace import ClosureRefused, EdgesAccepted, MatchChecked, ProposalSource, Trace

FloatArray = NDArray[np.float64]


class AcceptedEdge(NamedTuple):
    """A proposed edge R_i–R_j whose scan match converged: its match and the nodes its distance was measured at."""

    region: int
    match: RegionMatch
    node_i: int
    node_j: int


def edge_information(match: RegionMatch, config: RegionMatchConfig) -> FloatArray:
    """Information of a region-edge constraint: ICP's (optimistic: it ignores correspondence errors) plus a
    covariance floor, so one wrong match among many cannot pin the graph (the Huber kernel does the rest)."""
    floor = np.diag([config.sigma_xy**2, config.sigma_xy**2, config.sigma_theta**2])
    info = match.result.information
    if match.weak_direction is not None:
        # Degenerate match (a corridor): no information along its weak direction, a wide sigma there instead.
        e = np.zeros(3)
        e[:2] = match.weak_direction
        proj = np.eye(3) - np.outer(e, e)
        info = proj @ info @ proj
        floor = floor + config.degenerate_sigma**2 * np.outer(e, e)
    cov = np.linalg.pinv(info) + floor
    # ICP's (x, y) are the match translation in the reference frame; gtsam's BetweenFactor error is in
    # the frame of the relative pose itself: rotate by its heading.
    c, s = np.cos(match.result.pose[2]), np.sin(match.result.pose[2])
    to_body = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    return np.linalg.inv(to_body @ cov @ to_body.T)


def own_poses(p: Particle, particles: Sequence[Particle]) -> None:
    """Copy on write: before ``p`` changes a pose graph other particles share, it takes its own copy.

    Resampling leaves duplicates holding their parent's graph (``ParticleConfig.share_pose_graphs``). While
    they add the same odometry nodes the graph is advanced once per step for all of them
    (:func:`mapping.filter.proposal.add_node`); a constraint only one of them accepted is where their graphs part.
    The result is the same as copying at resampling — the same factors in the same order — at a fraction of the
    iSAM2 updates and copies.
    """
    if any(q is not p and q.poses is p.poses for q in particles):
        p.poses = p.poses.copy()


def emit_match(
    trace: Trace, p: Particle, ri: int, rj: int, proposal: Literal["edge", "adjacent"], match: RegionMatch, *,
    source: ProposalSource = "adjacent", descriptor_distance: float | None = None,
) -> None:
    r = match.result
    x, y, th = (float(v) for v in r.pose)
    trace.emit(MatchChecked(particle=p.id, region=ri, other=rj, proposal=proposal,
                            converged=bool(r.converged), reason=r.reason, fitness=float(r.fitness),
                            ref_node=match.ref_node, cur_node=match.cur_node, pose=(x, y, th), rmse=float(r.rmse),
                            source=source, descriptor_distance=descriptor_distance))  # fmt: skip


def consistent(p: Particle, accepted: list[AcceptedEdge], threshold: float) -> list[AcceptedEdge]:
    """Beyond the paper: drop the just-added closures that the re-solved graph disagrees with (squared
    Mahalanobis error above ``threshold``, without the robust kernel), worst first, re-solving after each, so
    one wrong match cannot bend the map (a consistency test in the spirit of switchable constraints).
    ``accepted`` are in the order their constraints were added: the pose graph's last records."""
    kept = list(accepted)
    while kept:
        first = len(p.poses.factors) - len(kept)
        chi = [p.poses.chi2(first + i) for i in range(len(kept))]
        worst = int(np.argmax(chi))
        if chi[worst] <= threshold:
            break
        p.poses.remove(first + worst)
        del kept[worst]
        update_after_closures(p)
    return kept


class ClosureCheck:
    """Verifies a round of sampled edges by scan matching and keeps the consistent ones; holds the closure
    verifier's odometry chain (``closures.pcm_chi2``, built on first use), which every particle shares."""

    def __init__(self, config: SemmapConfig, evidence: SharedEvidence, trace: Trace) -> None:
        self.config = config
        self.evidence = evidence
        self.trace = trace
        self._verifier: ClosureVerifier | None = None
        self._submaps: SubmapVerifier | None = None
        self._odometry: OdometryChain | None = None  # the dead-reckoned chain of PCM and odometry_chi2, on first use
        self._heading: HeadingCheck | None = None  # closures.heading_sigma0_deg, on first use
        #: closures.readmit_shared: the first closure of each node pair any particle's pose graph held
        self._pool: dict[tuple[int, int], FactorRecord] = {}
        self._place_submaps: SubmapVerifier | None = None  # place_recognition.submap_fitness, on first use
        self._travel = ChainTravel()  # place_recognition.heading_sigma0_deg: the chain's path and turn
        self._place_chain_check: HeadingCheck | None = None  # place_recognition.heading_chain_admits, on first use

    def verify(self, p: Particle, rnd: EdgeRound, particles: Sequence[Particle], *,
               at_finish: bool = False) -> list[AcceptedEdge]:
        """Scan-match each sampled edge of ``rnd``; a converged one becomes a pose-graph constraint (``p`` first
        takes its own graph if it shares it with one of ``particles``). Then the metric update (step 2) and the
        consistency checks; the kept edges join the topology and are returned in the order they were added.
        ``at_finish``: the round is one of the end-of-tour rounds (``closures.finish_graph_chi2``)."""
        cfg = self.config.closures
        nearest_pair = self.config.edges.distance == "nearest_pair"
        ri = rnd.region
        topo = p.topology
        # The round's matches all start from the estimate before any constraint: one batch (region_match.workers).
        matches = self.evidence.matching.match_regions_many([
            MatchRequest(
                topo.members[ri], topo.members[rj], rnd.guesses.get(rj, p.est), rnd.windows[rj],
                ref_anchor=rnd.ends[rj][1], cur_anchor=rnd.ends[rj][0] if nearest_pair else None,
            )
            for rj in rnd.sampled
        ])
        converged: list[AcceptedEdge] = []
        for rj, match in zip(rnd.sampled, matches):
            p.edges_tried += 1
            ni, nj = rnd.ends[rj]
            if self.trace:
                emit_match(self.trace, p, ri, rj, "edge", match, source=rnd.sources.get(rj, "spatial"),
                           descriptor_distance=rnd.place_distances.get(rj))
            if match.result.converged:
                converged.append(AcceptedEdge(rj, match, ni, nj))
            elif self.config.place_recognition.remember_refusals == "any" and is_appearance(rnd.sources.get(rj)):
                self._remember_refusal(ni, nj)
        if self.config.place_recognition.spatial_fallback and rnd.displaced:
            converged, rnd = self._spatial_fallback(p, rnd, matches, converged)
        verified = [a.region for a in converged]
        if cfg.odometry_chi2 is not None:
            converged = self._odometry_plausible(converged, cfg.odometry_chi2)
        if cfg.heading_sigma0_deg is not None:
            converged = self._heading_consistent(p, ri, converged)
        if self.config.place_recognition.heading_sigma0_deg is not None:
            converged = self._place_heading_consistent(p, converged, rnd)
        if cfg.submap_fitness is not None:
            converged = self._submap_verified(p, converged, rnd)
        elif self.config.place_recognition.submap_fitness is not None:
            converged = self._places_verified(converged, rnd)
        if cfg.spatial_ambiguity_nodes is not None and converged:
            converged = self._spatial_unambiguous(p, ri, converged, rnd, cfg.spatial_ambiguity_nodes)
        if at_finish and cfg.finish_graph_chi2 is not None and converged:
            converged = self._graph_consistent(p, ri, converged, cfg.finish_graph_chi2)
        accepted: list[AcceptedEdge] = []
        for a in converged:
            own_poses(p, particles)
            info = edge_information(a.match, self.config.region_match)
            p.poses.add_constraint(a.match.ref_node, a.match.cur_node, a.match.result.pose, information=info)
            accepted.append(a)
        if accepted:
            # 2. Metric update after loop closures: a few extra iSAM2 relinearisations.
            update_after_closures(p)
            if cfg.residual_chi2 is not None:
                accepted = consistent(p, accepted, cfg.residual_chi2)
            if cfg.pcm_chi2 is not None:
                accepted = self._verify_closures(p, accepted, cfg.pcm_chi2)
            if robust_backend.applies(self.config):  # a robust solve and/or the closure likelihood (robust_backend.py)
                accepted = robust_backend.revise(p, accepted, self.config, self.trace)
        for a in accepted:
            topo.accept_edge(ri, a.region)
            p.edges_accepted += 1
        if self.trace:
            kept = tuple(a.region for a in accepted)
            self.trace.emit(EdgesAccepted(particle=p.id, region=ri, accepted=kept,
                                          inconsistent=tuple(rj for rj in verified if rj not in kept)))
        return accepted

    def _spatial_fallback(self, p: Particle, rnd: EdgeRound, matches: Sequence[RegionMatch],
                          converged: list[AcceptedEdge]) -> tuple[list[AcceptedEdge], EdgeRound]:
        """Beyond the paper (``place_recognition.spatial_fallback``, :mod:`mapping.filter.place_fallback`): each
        appearance match that displaced a spatial proposal and failed (did not converge, or fails the place submap
        tests) is replaced by the spatial proposal's own match; the round is returned with those regions as spatial
        proposals (their ends, window and source), so the later checks treat them as the spatial prior's."""
        verifier = None
        if self.config.place_recognition.submap_fitness is not None and self.config.closures.submap_fitness is None:
            if self._place_submaps is None:
                self._place_submaps = place_verifier(self.config, self.evidence.store)
            verifier = self._place_submaps
        redo = failed_displacing(rnd, matches, verifier, self.config)
        if not redo:
            return converged, rnd
        nearest_pair = self.config.edges.distance == "nearest_pair"
        again = self.evidence.matching.match_regions_many(
            [spatial_request(p, rnd, rnd.sampled[k], nearest_pair=nearest_pair) for k in redo])
        ends, windows, sources = dict(rnd.ends), dict(rnd.windows), dict(rnd.sources)
        by_region = {a.region: a for a in converged}
        for k, match in zip(redo, again):
            rj = rnd.sampled[k]
            ends[rj], windows[rj] = rnd.displaced[rj]
            sources[rj] = "spatial"
            by_region.pop(rj, None)
            p.edges_tried += 1
            if self.trace:
                emit_match(self.trace, p, rnd.region, rj, "edge", match, source="spatial")
            if match.result.converged:
                by_region[rj] = AcceptedEdge(rj, match, *ends[rj])
        kept = [by_region[rj] for rj in rnd.sampled if rj in by_region]
        return kept, replace(rnd, ends=ends, windows=windows, sources=sources)

    def _graph_consistent(self, p: Particle, ri: int, converged: list[AcceptedEdge],
                          threshold: float) -> list[AcceptedEdge]:
        """Beyond the paper (``closures.finish_graph_chi2``, :mod:`mapping.filter.finish_consistency`): the finish
        round's converged matches that agree with ``p``'s pose graph before the round (χ² under the two nodes'
        relative covariance plus the match's); each refused one is reported (:class:`~mapping.trace.ClosureRefused`)."""
        pairs = [(a.match.ref_node, a.match.cur_node) for a in converged]
        covs = [np.linalg.inv(edge_information(a.match, self.config.region_match)) for a in converged]
        relative = p.poses.relative_covariances(pairs)
        bad = dict(graph_refuted(p.est, pairs, [a.match.result.pose for a in converged], covs, relative, threshold))
        for k in bad if self.trace else ():
            m = converged[k].match
            x, y, th = (float(c) for c in m.result.pose)
            self.trace.emit(ClosureRefused(particle=p.id, region=ri, other=converged[k].region, ref_node=m.ref_node,
                                           cur_node=m.cur_node, pose=(x, y, th), test="finish_graph", value=bad[k],
                                           bound=threshold))  # fmt: skip
        return [a for k, a in enumerate(converged) if k not in bad]

    def _odometry_chain(self) -> OdometryChain:
        """The registered odometry of every node so far, with the motion model's sigmas times
        ``closures.odometry_sigma_scale`` (with ``pose_graph.odometry_heading_sigma_scale``: the edges' own sigmas,
        calibrated as the pose graph's): one chain, grown as nodes arrive, for PCM's cycles and for the
        dead-reckoning check alike."""
        chain = self._odometry
        if chain is None:
            chain = self._odometry = OdometryChain(config=self.config.pose_graph,
                                                   sigma_scale=self.config.closures.odometry_sigma_scale)  # fmt: skip
        calibrated = self.config.pose_graph.odometry_heading_sigma_scale is not None
        while len(chain) < len(self.evidence.nodes):
            rel, sigmas = self.evidence.store.odometry_edge(len(chain))
            # With calibrated odometry the chain has the pose graph's own (calibrated) noise, else the motion model's.
            chain.append(rel, calibrated_sigmas(sigmas, config=self.config.pose_graph) if calibrated else None)
        return chain

    def _odometry_plausible(self, converged: list[AcceptedEdge], threshold: float) -> list[AcceptedEdge]:
        """Beyond the paper: the converged matches that agree with dead reckoning between their two nodes
        (:func:`~mapping.filter.closure_verification.odometry_refuted`; the closure at the constraint floor)."""
        chain = self._odometry_chain()
        match = self.config.region_match
        floor = np.diag([match.sigma_xy**2, match.sigma_xy**2, match.sigma_theta**2])
        closures = [Closure(a.match.ref_node, a.match.cur_node, a.match.result.pose, floor) for a in converged]
        bad = set(odometry_refuted(chain, closures, threshold))
        return [a for k, a in enumerate(converged) if k not in bad]

    def _heading_consistent(self, p: Particle, ri: int, converged: list[AcceptedEdge]) -> list[AcceptedEdge]:
        """Beyond the paper: the converged matches whose heading agrees with the registered odometry chain's between
        their two nodes within the bound at the chain's path length (:mod:`mapping.filter.heading_check`); each
        refused one is reported (:class:`~mapping.trace.ClosureRefused`)."""
        cfg = self.config.closures
        assert cfg.heading_sigma0_deg is not None
        check = self._heading
        if check is None:
            check = self._heading = HeadingCheck(cfg.heading_sigma0_deg, cfg.heading_drift_deg_per_sqrt_m,
                                                 cfg.heading_bound_sigmas)  # fmt: skip
        chain = self._odometry_chain()
        kept: list[AcceptedEdge] = []
        for a in converged:
            m = a.match
            v = check.verdict(chain, m.ref_node, m.cur_node, m.result.pose)
            if not v.refused:
                kept.append(a)
            elif self.trace:
                x, y, th = (float(c) for c in m.result.pose)
                self.trace.emit(ClosureRefused(particle=p.id, region=ri, other=a.region, ref_node=m.ref_node,
                                               cur_node=m.cur_node, pose=(x, y, th), test="heading",
                                               value=v.disagreement_deg, bound=v.bound_deg))  # fmt: skip
        return kept

    def _place_heading_consistent(self, p: Particle, converged: list[AcceptedEdge], rnd: EdgeRound
                                  ) -> list[AcceptedEdge]:
        """Beyond the paper: the converged matches without the appearance proposals whose heading disagrees with
        ``p``'s estimate beyond the bound at the path and turn its graph leaves between their two nodes
        (``place_recognition.heading_sigma0_deg``, :mod:`mapping.filter.place_heading`); each refused one is
        reported (:class:`~mapping.trace.ClosureRefused`)."""
        cfg = self.config.place_recognition
        assert cfg.heading_sigma0_deg is not None
        bound = PlaceHeadingBound(cfg.heading_sigma0_deg, cfg.heading_drift_deg_per_sqrt_m,
                                  cfg.heading_drift_deg_per_sqrt_deg, cfg.heading_bound_sigmas)  # fmt: skip
        self._travel.catch_up(len(self.evidence.nodes), lambda k: self.evidence.store.odometry_edge(k)[0])
        pairs = closure_pairs(p)
        chain = self._odometry_chain() if cfg.heading_chain_admits else None
        kept: list[AcceptedEdge] = []
        for a in converged:
            m = a.match
            if not rnd.sources.get(a.region, "spatial").startswith("place"):
                kept.append(a)
                continue
            v = bound.verdict(p.est, pairs, self._travel, m.ref_node, m.cur_node, float(m.result.pose[2]))
            if not v.refused or (chain is not None and not self._place_chain_heading(chain, m).refused):
                kept.append(a)
            elif self.trace:
                x, y, th = (float(c) for c in m.result.pose)
                self.trace.emit(ClosureRefused(particle=p.id, region=rnd.region, other=a.region, ref_node=m.ref_node,
                                               cur_node=m.cur_node, pose=(x, y, th), test="place_heading",
                                               value=v.gap_deg, bound=v.bound_deg))  # fmt: skip
        return kept

    def _place_chain_heading(self, chain: OdometryChain, m: RegionMatch) -> HeadingVerdict:
        """``place_recognition.heading_chain_admits``: the match's heading against the registered chain's between its
        two nodes, at the place bound's constants and the chain's path (:class:`HeadingCheck`)."""
        cfg = self.config.place_recognition
        assert cfg.heading_sigma0_deg is not None
        if self._place_chain_check is None:
            self._place_chain_check = HeadingCheck(cfg.heading_sigma0_deg, cfg.heading_drift_deg_per_sqrt_m,
                                                   cfg.heading_bound_sigmas)  # fmt: skip
        return self._place_chain_check.verdict(chain, m.ref_node, m.cur_node, m.result.pose)

    def _submap_verified(self, p: Particle, converged: list[AcceptedEdge], rnd: EdgeRound) -> list[AcceptedEdge]:
        """Beyond the paper: the converged matches that pass the submap tests (score, chain, ambiguity;
        :mod:`mapping.filter.closure_submaps`) and do not place R_i at two different places nearly equally well."""
        cfg = self.config.closures
        if self._submaps is None:
            self._submaps = SubmapVerifier(self.config, self.evidence.store, all_fields=False)
        passed: list[tuple[AcceptedEdge, SubmapVerdict]] = []
        for a in converged:
            verdict = self._submaps.verify(a.match.ref_node, a.match.cur_node, a.match.result.pose, rnd.windows[a.region][0])
            if verdict.accepted:
                passed.append((a, verdict))
        world = [compose(p.est[a.match.ref_node], a.match.result.pose) for a, _ in passed]
        twins = ambiguous_pairs(world, [v.score for _, v in passed], radius=cfg.ambiguity_radius,
                                ratio=cfg.ambiguity_ratio)
        return [a for k, (a, _) in enumerate(passed) if k not in twins]

    def _spatial_unambiguous(self, p: Particle, ri: int, converged: list[AcceptedEdge], rnd: EdgeRound,
                             min_nodes: int) -> list[AcceptedEdge]:
        """Beyond the paper (``closures.spatial_ambiguity_nodes``, :mod:`mapping.filter.spatial_ambiguity`): the
        converged matches without the long spatial-prior ones whose second correlative peak reaches
        ``closures.ambiguity_ratio`` of the first; each refused one is reported (:class:`~mapping.trace.ClosureRefused`,
        value the ratio of the peaks)."""
        if self.config.place_recognition.submap_fitness is not None:  # the same submaps and landscape: share them
            if self._place_submaps is None:
                self._place_submaps = place_verifier(self.config, self.evidence.store)
            verifier = self._place_submaps
        else:
            if self._submaps is None:
                self._submaps = SubmapVerifier(self.config, self.evidence.store, all_fields=False)
            verifier = self._submaps
        ratio = self.config.closures.ambiguity_ratio
        bad = ambiguous_spatial(verifier, [(a.region, a.match.ref_node, a.match.cur_node, a.match.result.pose)
                                           for a in converged], rnd.sources, rnd.windows, min_nodes=min_nodes,
                                ratio=ratio)
        for k, (peak, second) in bad.items() if self.trace else ():
            m = converged[k].match
            x, y, th = (float(c) for c in m.result.pose)
            self.trace.emit(ClosureRefused(particle=p.id, region=ri, other=converged[k].region, ref_node=m.ref_node,
                                           cur_node=m.cur_node, pose=(x, y, th), test="spatial_ambiguity",
                                           value=second / peak if peak > 0.0 else float("inf"), bound=ratio))
        return [a for k, a in enumerate(converged) if k not in bad]

    def _places_verified(self, converged: list[AcceptedEdge], rnd: EdgeRound) -> list[AcceptedEdge]:
        """Beyond the paper: the converged matches without the appearance proposals that fail the submap tests
        (``place_recognition.submap_fitness``, :mod:`mapping.filter.place_verification`)."""
        if self._place_submaps is None:
            self._place_submaps = place_verifier(self.config, self.evidence.store)
        bad = refused_places(self._place_submaps, [(a.region, a.match.ref_node, a.match.cur_node,
                                                    a.match.result.pose) for a in converged], rnd.sources, rnd.windows)
        if self.config.place_recognition.remember_refusals is not None:
            for k in bad:
                self._remember_refusal(converged[k].node_i, converged[k].node_j)
        return [a for k, a in enumerate(converged) if k not in bad]

    def _remember_refusal(self, ni: int, nj: int) -> None:
        """``place_recognition.remember_refusals``: the appearance proposal of ``ni`` looking like ``nj`` is not
        proposed again (:mod:`mapping.filter.place_memory`)."""
        self.evidence.refused_places.refuse(ni, nj, nodes=len(self.evidence.nodes),
                                            submap_nodes=self.config.closures.submap_nodes)

    def _verify_closures(self, p: Particle, accepted: list[AcceptedEdge], threshold: float) -> list[AcceptedEdge]:
        """Beyond the paper: pairwise consistency maximisation (:mod:`mapping.filter.closure_verification`) over all
        of ``p``'s region-edge constraints. Refuted ones leave the pose graph; an old one also takes its region edge
        with it unless a kept closure joins the same two regions (a merge it caused stays: left to do). Each
        refuted closure costs the particle ``closures.refuted_log_weight``. Returns the kept part of ``accepted``
        (the pose graph's last constraints)."""
        chain = self._odometry_chain()
        verifier = self._verifier
        span = self.config.closures.pcm_pair_nodes
        if verifier is None or verifier.threshold != threshold:
            # closures.pcm_pair_nodes: the cycles over short chain stretches only (mapping/filter/local_pcm.py).
            verifier = self._verifier = ClosureVerifier(threshold, chain) if span is None else \
                LocalClosureVerifier(threshold, chain, span=span)
        if self.config.closures.readmit_revisit_nodes is not None:
            return self._readmit(p, accepted, verifier, self.config.closures.readmit_revisit_nodes)
        positions = [i for i, r in enumerate(p.poses.factors) if r.kind == "constraint"]
        records = [p.poses.factors[i] for i in positions]
        bad = verifier.refuted([Closure(*r.keys, r.measurement, np.linalg.inv(r.information)) for r in records])
        if not bad:
            return accepted
        first_new = len(p.poses.factors) - len(accepted)
        _remove_closures(p, records, positions, bad, [r for i, r in enumerate(records) if i not in bad], first_new)
        update_after_closures(p)
        self._charge_refuted(p, len(bad))
        return _kept_new(accepted, positions, bad, first_new)

    def _readmit(self, p: Particle, accepted: list[AcceptedEdge], verifier: ClosureVerifier,
                 span: int) -> list[AcceptedEdge]:
        """``closures.readmit_revisit_nodes``: PCM per revisit over the pose graph's closures and those taken out
        before (``p.withheld``; :func:`~mapping.filter.closure_readmission.revisit_choice`). A graph closure outside
        its revisit's kept set leaves the graph (with its region edge, as in :meth:`_verify_closures`) and is withheld;
        a withheld one inside re-enters the graph with its region edge. A merge a closure caused is not revised.
        Each closure taken out of the graph costs ``closures.refuted_log_weight`` unless it only waits for its
        revisit's quorum (``closures.readmit_quorum``); a re-admitted one gives nothing back. Returns the kept part
        of ``accepted``."""
        positions = [i for i, r in enumerate(p.poses.factors) if r.kind == "constraint"]
        records = [p.poses.factors[i] for i in positions] + list(p.withheld)
        if self.config.closures.readmit_shared:
            # The matches are evidence every particle shares: the revisit votes over the closures all particles found.
            # One vote per node pair: the particles' matches of one pair are one observation, not several.
            own = {_pair(r) for r in records}
            for r in records:
                self._pool.setdefault(_pair(r), r)
            records += [r for k, r in self._pool.items() if k not in own]
        closures = [Closure(*r.keys, r.measurement, np.linalg.inv(r.information)) for r in records]
        n_own = len(positions) + len(p.withheld)  # the pool's other closures follow (closures.readmit_shared)
        choice = revisit_choice(verifier, closures, span, self.config.closures.readmit_quorum)
        keep, waiting = set(choice.kept), set(choice.waiting)
        n_graph = len(positions)
        bad = [i for i in range(n_graph) if i not in keep]
        back = [i for i in range(n_graph, len(records)) if i in keep]
        if not bad and not back:
            return accepted
        first_new = len(p.poses.factors) - len(accepted)
        region = p.topology.region_of
        _remove_closures(p, records, positions, bad, [r for i, r in enumerate(records) if i in keep], first_new)
        for i in back:
            r = records[i]
            p.poses.add_constraint(r.keys[0], r.keys[1], r.measurement, information=r.information, huber=r.huber)
            p.topology.accept_edge(region[r.keys[0]], region[r.keys[1]])
        p.withheld = tuple(r for i, r in enumerate(records[:n_own]) if i not in keep)
        update_after_closures(p)
        # A closure waiting for its revisit's quorum is not refuted.
        self._charge_refuted(p, sum(i not in waiting for i in bad))
        return _kept_new(accepted, positions, bad, first_new)

    def _charge_refuted(self, p: Particle, n: int) -> None:
        """``n`` closures refuted: each costs ``p`` ``closures.refuted_log_weight``, and ``p`` counts them."""
        penalty = self.config.closures.refuted_log_weight * n
        p.log_weight += penalty
        p.cumulative += penalty
        p.closures_refuted += n


def _pair(r: FactorRecord) -> tuple[int, int]:
    """A closure's two nodes, older first (the pool's key: the first match of a pair any particle held)."""
    return min(r.keys), max(r.keys)


def _remove_closures(p: Particle, records: Sequence[FactorRecord], positions: Sequence[int], bad: Sequence[int],
                     kept: Sequence[FactorRecord], first_new: int) -> None:
    """Take the closures ``bad`` (indices into ``records``, at pose-graph ``positions``) out of ``p``'s pose graph;
    an old one (before ``first_new``) also takes its region edge unless a ``kept`` closure joins the same regions."""
    region = p.topology.region_of
    kept_pairs = {frozenset((region[r.keys[0]], region[r.keys[1]])) for r in kept}
    for i in reversed(bad):
        a, b = records[i].keys
        if positions[i] < first_new and frozenset((region[a], region[b])) not in kept_pairs:
            p.topology.accepted.discard((min(region[a], region[b]), max(region[a], region[b])))
        p.poses.remove(positions[i])


def _kept_new(accepted: list[AcceptedEdge], positions: Sequence[int], bad: Sequence[int],
              first_new: int) -> list[AcceptedEdge]:
    """The part of ``accepted`` (the pose graph's constraints from ``first_new`` on) that ``bad`` did not remove."""
    new_bad = {positions[i] - first_new for i in bad if positions[i] >= first_new}
    return [c for k, c in enumerate(accepted) if k not in new_bad]
