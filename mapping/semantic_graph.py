"""The semantic-graph mapper: Algorithm 1 of Hemachandra et al. (ICRA 2014) as one short loop.

For every new node, each particle (eq. 3-4):

1. adds the node to its current region and its iSAM2 pose graph (odometry edge);
2. proposes a new region by spectral bisection of the current region (eq. 6, §IV-A.1);
3. when a region was created, samples region edges from the spatial-semantic prior
   (eq. 7-11, §IV-A.2) and accepts those whose scan match converges, as pose-graph constraints;
4. merges the new region into a connected one whose laser points explain it (§IV-A.3);
5. updates the metric map (eq. 12, iSAM2) and the semantic layer (§IV-C, :mod:`mapping.semantic_layer`);
6. re-weights by the laser likelihood of the new scan (§IV-D);

then the weights are normalised and the particles resampled when the effective sample size
falls below half the count. Everything random draws from one seeded generator, so a run is
exactly reproducible. Work that does not depend on the particle (node scans, overlap values,
bisections of one node set, region matches from one initial guess) is shared through
:class:`~mapping.shared_evidence.SharedEvidence`.

Collaborators are declared at construction: the semantic layer factory, the narration that grounds utterances
(:class:`Narrator`, by default :class:`~mapping.language.grounding.Narration` when language is on) and the
observers that watch each step (:mod:`mapping.trace`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from mapping.config import SemmapConfig
from mapping.events import (
    AnyEvent, AppearanceEvent, ImageEvent, OdometryEvent, ScanEvent, UtteranceEvent, WithdrawEvent,
)  # fmt: skip
from mapping.geometry import between, compose, inverse
from mapping.closure_verification import Closure, ClosureVerifier, OdometryChain
from mapping.language.grounding import Narration
from mapping.nodes import Node, NodeBuilder
from mapping.odometry import ScanPoser
from mapping.particle import Particle
from mapping.particle_weights import effective_sample_size, normalise_log_weights, systematic_resample
from mapping.place_recognition import PlaceIndex, PlaceRecognizer
from mapping.pose_graph import PoseGraph
from mapping.region_bisection import bisection_probability
from mapping.region_edges import sample_edges, semantic_prior, spatial_prior
from mapping.semantic_layer import SemanticLayer
from mapping.semantics.builtin import SceneClassifiers, observe_builtin, semantic_layer_factory, wants_builtin
from mapping.shared_evidence import MatchRequest, RegionMatch, SharedEvidence
from mapping.topology import Topology
from mapping.uncertainty import ParticleBelief
from mapping.trace import (
    BisectionProposed, EdgesAccepted, EdgesProposed, MapperObserver, MatchChecked, NodeAdded, ParticleWeighted,
    ProposalRoundDone, RegionsMerged, Resampled, Trace,
)  # fmt: skip

SemanticsFactory = Callable[[], SemanticLayer]


class Narrator(Protocol):
    """What the mapper asks of its narration (§IV-C.2): ground an utterance in every particle, take one back,
    ground the live ones again on the final map. :class:`~mapping.language.grounding.Narration` is one."""

    @property
    def heard(self) -> Mapping[str, object]:
        """Utterance key → what was heard under it (grounded utterances only)."""
        ...

    def hear(self, particles: list[Particle], text: str, *, node: int, key: str | None = None,
             offset: NDArray[np.float64] | None = None) -> object: ...

    def withdraw(self, particles: list[Particle], key: str) -> None: ...

    def reground(self, particles: list[Particle]) -> None: ...


class SemanticGraphMapper:
    """Feed tour events with :meth:`push` (or :meth:`run`); read particles, nodes and the ML particle.

    ``semantics`` makes each particle's semantic layer (default: from ``config.semantics``); ``narration`` grounds
    the utterances (default: a :class:`Narration` with ``config.language`` and the observers when
    ``language.enabled``, else none); ``observers`` are called with each step's :mod:`mapping.trace` event.
    """

    def __init__(
        self,
        config: SemmapConfig | None = None,
        *,
        semantics: SemanticsFactory | None = None,
        narration: Narrator | None = None,
        observers: Sequence[MapperObserver] = (),
    ) -> None:
        self.config = config or SemmapConfig()
        self.trace = Trace(observers)
        if narration is None and self.config.language.enabled:
            narration = Narration(self.config.language, trace=self.trace)
        self.narration: Narrator | None = narration
        self.rng = np.random.default_rng(self.config.particles.seed)
        self.evidence = SharedEvidence(self.config)
        self._verifier: ClosureVerifier | None = None  # closure_pcm_chi2: built on first use
        self._places: PlaceRecognizer | None = None  # place_recognition: built on first use
        self._poser = ScanPoser()
        self._builder = NodeBuilder(spacing=self.config.nodes.spacing)
        factory = semantics or semantic_layer_factory(self.config.semantics)
        self.scene = SceneClassifiers.from_config(self.config.semantics)  # built-in laser/camera classifiers
        self.particles = [
            Particle(id=i, topology=Topology(), poses=PoseGraph(config=self.config.pose_graph), semantics=factory())
            for i in range(self.config.particles.count)
        ]
        self.utterances: list[tuple[UtteranceEvent, int]] = []  # (event, node at that time), for §IV-C.2
        self.withdrawn: dict[int, WithdrawEvent] = {}  # utterance index → the event that took it back
        self.images: list[tuple[ImageEvent, int]] = []
        self._pending_appearance: list[AppearanceEvent] = []
        self.resamples = 0
        self.ess_history: list[float] = []
        self._closed = False

    # -- input ---------------------------------------------------------------------------
    @property
    def nodes(self) -> list[Node]:
        return self.evidence.nodes

    def run(self, events: Iterable[AnyEvent], *, progress: Callable[[int], None] | None = None) -> SemanticGraphMapper:
        for ev in events:
            made = self.push(ev)
            if made and progress is not None:
                progress(len(self.nodes))
        self.finish()
        return self

    def push(self, event: AnyEvent) -> int:
        """Feed one event; returns how many nodes it created."""
        made = 0
        if isinstance(event, (OdometryEvent, ScanEvent)):
            for scan, odom in self._poser.push(event):
                made += self._take_scan(scan, odom)
        elif isinstance(event, AppearanceEvent):
            if self.nodes:
                self._observe(event, self.nodes[-1].id)
            else:
                self._pending_appearance.append(event)
        elif isinstance(event, UtteranceEvent):
            self.utterances.append((event, len(self.nodes) - 1))
            if self.narration is not None and self.nodes:  # §IV-C.2: ground into every particle
                self.narration.hear(self.particles, event.text, node=len(self.nodes) - 1,
                                    key=f"utterance:{len(self.utterances) - 1}", offset=self._since_node(event.t))
        elif isinstance(event, WithdrawEvent):
            self._withdraw(event)
        elif isinstance(event, ImageEvent):
            self.images.append((event, len(self.nodes) - 1))
            probs = self.scene.camera(event) if self.nodes else None
            for p in self.particles if probs is not None else ():
                observe_builtin(p.semantics, self.nodes[-1].id, "camera", probs)
        return made

    def _since_node(self, t: float) -> np.ndarray | None:
        """The odometry motion from the latest node to time ``t``, in the node's frame (None with
        ``language.utterance_pose = "node"``): the guide speaks between nodes, and turning on the spot makes none."""
        if self.config.language.utterance_pose == "node":
            return None
        now = self._poser.odometry.pose_at(t)
        return None if now is None else between(self.nodes[-1].odom, now)

    def _withdraw(self, event: WithdrawEvent) -> None:
        """Take utterance ``event.utterance`` back: its factors leave every particle and later re-groundings skip
        it. ValueError for an utterance not heard yet or withdrawn already (readers check this first, naming the
        line)."""
        k = event.utterance
        if k >= len(self.utterances) or k in self.withdrawn:
            why = "was withdrawn already" if k in self.withdrawn else f"is not one of the {len(self.utterances)} heard"
            raise ValueError(f"withdraw: utterance {k} {why}")
        self.withdrawn[k] = event
        if self.narration is not None and f"utterance:{k}" in self.narration.heard:  # grounded (after a node)
            self.narration.withdraw(self.particles, f"utterance:{k}")

    def finish(self) -> None:
        """End of the stream: scans still waiting for odometry take the latest reading, and the current
        region is closed as if the robot had left it (its edges proposed and merge tested), so that a tour
        ending where it started is not scored on a region the filter never got to close; with
        ``finish_proposals`` (default "edges", beyond the paper) every other region then draws its edges once more;
        last, the tour's allocentric utterances are grounded again on the final map."""
        for scan, odom in self._poser.flush():
            self._take_scan(scan, odom)
        if self._closed or not self.nodes or self.config.topology.baseline == "fixed":
            return
        self._closed = True
        for p in self.particles:
            self._connect(p, p.topology.current_region, merge=True, exclude_current=False)
        final = self.config.topology.finish_proposals
        for p in self.particles if final != "current" else ():
            # Every other region draws its edges once more on the final estimate (a revisit whose edge was
            # not drawn, or whose match failed from a worse estimate, gets a second chance). After the default
            # round of every particle, so with "edges" the maps only gain edges.
            for ri in p.topology.regions():
                if ri in p.topology.members and ri != p.topology.current_region:
                    self._connect(p, ri, merge=final == "merge", exclude_current=False)
        self._normalise_and_resample()
        if self.narration is not None:
            # A referent is often mapped only after it was described: ground every allocentric utterance once
            # more on the final topology and poses (docs/language.md, re-grounding).
            self.narration.reground(self.particles)

    def _take_scan(self, scan: ScanEvent, odom: np.ndarray) -> int:
        node, posed = self._builder.push(scan, odom)
        if node is not None:
            self.evidence.add_node(node)
        self.evidence.add_posed_scan(posed)
        if node is not None:
            self._add_node(node)
        return int(node is not None)

    def _observe(self, event: AppearanceEvent, node: int) -> None:
        for p in self.particles:
            p.semantics.observe_appearance(node, event.source, dict(event.probs))

    # -- Algorithm 1 ------------------------------------------------------------------------
    def _add_node(self, node: Node) -> None:
        if self.trace:
            self.trace.emit(NodeAdded(node=node.id, t=node.t))
        # Built-in laser scene classifier: once per node, same output for every particle; skipped once the
        # tour's own laser appearance events replaced it (tour-log contract, docs/semantic-layer.md).
        probs = self.scene.laser(node) if wants_builtin(self.particles[0].semantics, "laser") else None
        for p in self.particles if probs is not None else ():
            observe_builtin(p.semantics, node.id, "laser", probs)
        for p in self.particles:
            self._step(p, node)
        if node.id == 0:
            for ev in self._pending_appearance:
                self._observe(ev, 0)
            self._pending_appearance.clear()
        self._normalise_and_resample()

    def _step(self, p: Particle, node: Node) -> None:
        k = node.id
        # 1. Add the node to the current region and the pose graph (odometry edge).
        new_region = self._allocate_region(p, k)
        region = p.topology.add_node(k, new_region)
        p.semantics.add_node(k, region)
        if k == 0:
            p.poses.add_node(0, np.zeros(3))
            p.poses.update()
        elif k not in p.poses:  # else a particle sharing this graph (copy on write) already added node k
            rel, sigmas = self.evidence.odometry_edge(k)
            p.poses.add_node(k, compose(p.est[k - 1], rel), odometry_from=k - 1, relative=rel, sigmas=sigmas)
            if not self.config.pose_graph.batch_odometry:
                p.poses.update()
        self._append_estimate(p, k)
        if self.config.topology.baseline == "fixed":
            if new_region is not None and k > 0:
                previous = p.topology.region_of[k - 1]
                self._connect(p, previous, merge=False)
        else:
            # 2. Probabilistic bisection of the current region (eq. 6).
            created = self._bisect(p, region)
            if created is not None:
                # 3-4. Edge proposals, scan-match verification, merge.
                self._connect(p, created, merge=True)
            elif self._proposes_from_current(p, region):
                # Beyond the paper: a region that keeps growing (a long corridor) also proposes edges from
                # itself, so loop closures do not wait for the next split (TopologyConfig.current_proposals_every).
                self._connect(p, region, merge=False, exclude_current=False)
        # 6. Weight by the laser likelihood of the new scan.
        ll = self.evidence.scan_log_likelihood(node.id, p.est)
        p.log_weight += ll
        p.cumulative += ll
        if self.trace:
            self.trace.emit(ParticleWeighted(particle=p.id, node=k, log_likelihood=float(ll)))

    def _proposes_from_current(self, p: Particle, region: int) -> bool:
        every = self.config.topology.current_proposals_every
        return every > 0 and len(p.topology.members[region]) % every == 0

    def _allocate_region(self, p: Particle, k: int) -> int | None:
        """Baseline (old framework): a new sequential region every ``baseline_region_nodes`` nodes."""
        if k == 0:
            return None
        cfg = self.config.topology
        if cfg.baseline == "fixed" and len(p.topology.members[p.topology.current_region]) >= cfg.baseline_region_nodes:
            return p.topology.new_region()
        return None

    def _bisect(self, p: Particle, region: int) -> int | None:
        """Split ``region`` with probability 1/(1+α Nc³); the part without the new node becomes R_i."""
        members = p.topology.members[region]
        min_side = self.config.topology.min_region_nodes
        if len(members) < 2 * min_side:
            return None
        nodes = tuple(members)  # before the split changes ``members``
        cut = self.evidence.bisection(nodes, p.est)
        moved = [n for n, side in zip(nodes, cut.labels) if not side]
        prob = bisection_probability(cut.ncut, alpha=self.config.bisection.alpha)
        outcome: Literal["accepted", "rejected", "small_side"]
        if len(moved) < min_side or len(nodes) - len(moved) < min_side:
            outcome = "small_side"
        else:
            outcome = "rejected" if self.rng.random() >= prob else "accepted"
        created = None
        if outcome == "accepted":
            created = p.topology.split(region, moved)
            p.semantics.split(region, created, moved)
        if self.trace:
            self.trace.emit(BisectionProposed(
                particle=p.id, region=region, members=nodes, moved=tuple(moved), ncut=float(cut.ncut),
                probability=float(prob), outcome=outcome, created=created,
            ))  # fmt: skip
        return created

    def _connect(self, p: Particle, ri: int, *, merge: bool, exclude_current: bool = True) -> None:
        """Sample edges from R_i to other regions (eq. 7-11), verify them by scan matching, then merge."""
        cfg = self.config.topology
        topo = p.topology
        rc = topo.current_region if exclude_current else -1
        mi = topo.mean_node(ri, p.est)
        existing = topo.neighbours(ri)
        labels_i = p.semantics.label_distribution(ri)
        probs: dict[int, float] = {}
        windows: dict[int, tuple[float, float]] = {}
        ends: dict[int, tuple[int, int]] = {}
        for rj in topo.regions():
            if rj in (ri, rc) or rj in existing:
                continue
            ni, nj = self._edge_ends(p, ri, rj, mi)
            if np.hypot(*(p.est[ni, :2] - p.est[nj, :2])) <= cfg.edge_radius:
                ends[rj] = (ni, nj)
        covs = p.poses.relative_covariances(list(ends.values()))  # one joint marginal for all candidates
        for (rj, (ni, nj)), rel_cov in zip(ends.items(), covs):
            px = spatial_prior(p.est[ni], p.est[nj], rel_cov[:2, :2], gamma=cfg.gamma)
            ps = semantic_prior(labels_i, p.semantics.label_distribution(rj))
            ps = cfg.semantic_prior_floor + (1.0 - cfg.semantic_prior_floor) * ps
            probs[rj] = px * ps
            windows[rj] = self._search_window(rel_cov if cfg.window_covariance == "relative" else self._summed_cov(p, ni, nj))
        guesses: dict[int, np.ndarray] = {}  # a candidate's estimate moved to its appearance match (place_recognition)
        if cfg.place_recognition:  # appearance overrides the spatial guess, which is what drift makes wrong
            for rj, (ni, nj, moved) in self._place_candidates(p, ri, skip={ri, rc, *existing}).items():
                ends[rj], probs[rj], guesses[rj] = (ni, nj), max(probs.get(rj, 0.0), cfg.place_prior), moved
                windows[rj] = (cfg.search_xy_max, cfg.search_theta_min_deg)
        accepted = []
        # Every draw of eq. 7a, then the most probable max_edge_proposals of them (what sample_edges keeps).
        drawn = sample_edges(probs, rng=self.rng, max_edges=len(probs))
        sampled = drawn[: cfg.max_edge_proposals]
        if self.trace:
            self.trace.emit(EdgesProposed(
                particle=p.id, region=ri, excluded=rc,
                candidates=tuple(sorted(probs.items(), key=lambda kv: (-kv[1], kv[0]))), drawn=tuple(drawn),
                sampled=tuple(sampled), merge=merge, at_finish=self._closed,
            ))  # fmt: skip
        # The round's matches all start from the estimate before any constraint: one batch (match_workers).
        matches = self.evidence.match_regions_many([
            MatchRequest(
                topo.members[ri], topo.members[rj], guesses.get(rj, p.est), windows[rj], ref_anchor=ends[rj][1],
                cur_anchor=ends[rj][0] if cfg.edge_distance == "nearest_pair" else None,
            )
            for rj in sampled
        ])
        for rj, match in zip(sampled, matches):
            p.edges_tried += 1
            ni, nj = ends[rj]
            if self.trace:
                self._emit_match(p, ri, rj, "edge", match)
            if not match.result.converged:
                continue
            self._own_poses(p)
            p.poses.add_constraint(match.ref_node, match.cur_node, match.result.pose, information=self._edge_information(match))
            accepted.append((rj, match, ni, nj))
        verified = [rj for rj, *_ in accepted]
        if accepted:
            # 5. Metric update after loop closures: a few extra iSAM2 relinearisations.
            p.poses.update(iterations=3)
            self._refresh_estimates(p)
            if cfg.closure_chi2 is not None:
                accepted = self._consistent(p, accepted, cfg.closure_chi2)
            if cfg.closure_pcm_chi2 is not None:
                accepted = self._verify_closures(p, accepted, cfg.closure_pcm_chi2)
        for rj, *_ in accepted:
            topo.accept_edge(ri, rj)
            p.edges_accepted += 1
        if self.trace:
            kept = tuple(rj for rj, *_ in accepted)
            self.trace.emit(EdgesAccepted(particle=p.id, region=ri, accepted=kept,
                                          inconsistent=tuple(rj for rj in verified if rj not in kept)))
        if merge:
            self._merge(p, ri, rc, mi, existing, accepted)
        if self.trace:
            self.trace.emit(ProposalRoundDone(particle=p.id, region=ri))

    def _merge(self, p: Particle, ri: int, rc: int, mi: int, existing: set[int], accepted: list) -> None:  # type: ignore[type-arg]
        """Step 4 (§IV-A.3): merge R_i into the regions whose laser points explain it: those just connected by an
        ``accepted`` edge and (with ``merge_adjacent_overlap``) the ``existing`` neighbours that look alike."""
        cfg = self.config.topology
        topo = p.topology
        # Regions already connected to R_i (through consecutive nodes) are merge-tested too when
        # ``merge_adjacent_overlap`` is set (eq. 7a proposes only new edges, but §IV-A.3 tests "each region to
        # which it is connected"): a revisit that starts right where the old visit's region ended is adjacent to
        # it. Neighbouring rooms also see into each other through their door, so these merges need a stricter
        # share of explained points than a revisit found by a proposed edge.
        adjacent: list[tuple[int, object]] = []
        if cfg.merge_adjacent_overlap is not None:
            gated: list[tuple[int, MatchRequest]] = []
            for rj in sorted(existing - {rc}):
                mj = self._anchor_node(p, rj, mi)
                # The similarity gate reads cached overlaps; the region match is a correlative search: gate first.
                if not self._similar(p, topo.members[ri], topo.members[rj], mi, mj):
                    continue
                window = self._search_window(self._summed_cov(p, mi, mj))
                gated.append((rj, MatchRequest(topo.members[ri], topo.members[rj], p.est, window, ref_anchor=mj)))
            found = self.evidence.match_regions_many([req for _, req in gated])
            if self.trace:
                for (rj, _), match in zip(gated, found):
                    self._emit_match(p, ri, rj, "adjacent", match)
            adjacent = [(rj, match) for (rj, _), match in zip(gated, found) if match.result.converged]
        # Merge test (§IV-A.3) against the regions just connected by an accepted edge and the adjacent ones
        # that passed the similarity gate above. "...whether it is possible to merge with each region to which
        # it is connected": every region that passes joins one region (the best-fitting keeps its id), so a
        # revisit spanning two earlier regions of one place unites them.
        size_i = len(topo.members[ri])
        target: int | None = None
        gate = cfg.merge_edge_similarity
        tests: list[tuple[int, object, float | None, Literal["accepted_edge", "adjacent"]]] = [
            (rj, m, cfg.merge_overlap, "accepted_edge")
            for rj, m, ni, nj in accepted
            if gate is None or self._similar(p, topo.members[ri], topo.members[rj], ni, nj, threshold=gate)
        ]
        tests += [(rj, m, cfg.merge_adjacent_overlap, "adjacent") for rj, m in adjacent]
        for rj, match, share, test in sorted(tests, key=lambda a: -a[1].result.fitness):  # type: ignore[attr-defined]
            if not self.evidence.explains(match, size_i, len(topo.members[rj]), share=share):
                continue
            if target is None:
                keep, absorb = rj, ri
                target = rj
            else:
                keep, absorb = target, rj
            topo.merge(keep, absorb)
            p.semantics.merge(keep, absorb)
            p.merges += 1
            if self.trace:
                self.trace.emit(RegionsMerged(particle=p.id, keep=keep, absorb=absorb, test=test))

    def _emit_match(self, p: Particle, ri: int, rj: int, proposal: Literal["edge", "adjacent"], match: RegionMatch) -> None:
        r = match.result
        self.trace.emit(MatchChecked(particle=p.id, region=ri, other=rj, proposal=proposal,
                                     converged=bool(r.converged), reason=r.reason, fitness=float(r.fitness)))

    def _own_poses(self, p: Particle) -> None:
        """Copy on write: before ``p`` changes a pose graph other particles share, it takes its own copy.

        Resampling leaves duplicates holding their parent's graph (``ParticleConfig.share_pose_graphs``). While
        they add the same odometry nodes the graph is advanced once per step for all of them (:meth:`_step`);
        a constraint only one of them accepted is where their graphs part. The result is the same as copying
        at resampling — the same factors in the same order — at a fraction of the iSAM2 updates and copies.
        """
        if any(q is not p and q.poses is p.poses for q in self.particles):
            p.poses = p.poses.copy()

    def _consistent(self, p: Particle, accepted: list, threshold: float) -> list:  # type: ignore[type-arg]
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
            p.poses.update(iterations=3)
            self._refresh_estimates(p)
        return kept

    def _place_candidates(self, p: Particle, ri: int, *, skip: set[int]) -> dict[int, tuple[int, int, np.ndarray]]:
        """Beyond the paper: regions proposed by appearance (:mod:`mapping.place_recognition`), at any distance. For
        each region some node of R_i looks like (the best-matching pair first, at most ``max_edge_proposals``): the
        pair of nodes and the particle's estimate with R_i moved rigidly onto the match (R_i's node on the other's
        position, turned by the descriptor's heading), from which the scan match starts."""
        cfg = self.config.topology
        places = self._places
        if places is None:
            places = self._places = PlaceRecognizer(
                PlaceIndex(), cfg.place_max_distance, cfg.place_min_separation, cfg.place_candidates
            )  # fmt: skip
        relatives = [self.evidence.odometry_edge(k)[0] for k in range(len(self.nodes))]
        places.catch_up(relatives, [n.points for n in self.nodes])
        members = p.topology.members[ri]
        best: dict[int, tuple[float, int, int, float]] = {}
        for n in members:
            for m in places.matches(n):
                rj = p.topology.region_of[m.node]
                if rj not in skip and (rj not in best or m.distance < best[rj][0]):
                    best[rj] = (m.distance, n, m.node, m.yaw)
        out: dict[int, tuple[int, int, np.ndarray]] = {}
        for rj, (_, ni, nj, yaw) in sorted(best.items(), key=lambda kv: (kv[1][0], kv[0]))[: cfg.max_edge_proposals]:
            move = compose(compose(p.est[nj], np.array([0.0, 0.0, yaw])), inverse(p.est[ni]))
            moved = p.est.copy()
            moved[members] = compose(move, p.est[members])
            out[rj] = (ni, nj, moved)
        return out

    def _verify_closures(self, p: Particle, accepted: list, threshold: float) -> list:  # type: ignore[type-arg]
        """Beyond the paper: pairwise consistency maximisation (:mod:`mapping.closure_verification`) over all of
        ``p``'s region-edge constraints. Refuted ones leave the pose graph; an old one also takes its region edge
        with it unless a kept closure joins the same two regions (a merge it caused stays: left to do). Each
        refuted closure costs the particle ``closure_refuted_log_weight``. Returns the kept part of ``accepted``
        (the pose graph's last constraints)."""
        verifier = self._verifier
        if verifier is None or verifier.threshold != threshold:
            scale = self.config.topology.closure_odometry_sigma_scale
            chain = OdometryChain(config=self.config.pose_graph, sigma_scale=scale)
            verifier = self._verifier = ClosureVerifier(threshold, chain)
        while len(verifier.chain) < len(self.nodes):
            verifier.chain.append(self.evidence.odometry_edge(len(verifier.chain))[0])
        positions = [i for i, r in enumerate(p.poses.factors) if r.kind == "constraint"]
        records = [p.poses.factors[i] for i in positions]
        bad = verifier.refuted([Closure(*r.keys, r.measurement, np.linalg.inv(r.information)) for r in records])
        if not bad:
            return accepted
        first_new = len(p.poses.factors) - len(accepted)
        region = p.topology.region_of
        kept_pairs = {frozenset((region[r.keys[0]], region[r.keys[1]])) for i, r in enumerate(records) if i not in bad}
        for i in reversed(bad):
            a, b = records[i].keys
            if positions[i] < first_new and frozenset((region[a], region[b])) not in kept_pairs:
                p.topology.accepted.discard((min(region[a], region[b]), max(region[a], region[b])))
            p.poses.remove(positions[i])
        p.poses.update(iterations=3)
        self._refresh_estimates(p)
        penalty = self.config.topology.closure_refuted_log_weight * len(bad)
        p.log_weight += penalty
        p.cumulative += penalty
        p.closures_refuted += len(bad)
        new_bad = {positions[i] - first_new for i in bad if positions[i] >= first_new}
        return [c for k, c in enumerate(accepted) if k not in new_bad]

    def _edge_information(self, match) -> np.ndarray:  # type: ignore[no-untyped-def]
        """Information of a region-edge constraint: ICP's (optimistic: it ignores correspondence errors) plus a
        covariance floor, so one wrong match among many cannot pin the graph (the Huber kernel does the rest)."""
        cfg = self.config.topology
        floor = np.diag([cfg.edge_sigma_xy**2, cfg.edge_sigma_xy**2, cfg.edge_sigma_theta**2])
        info = match.result.information
        if match.weak_direction is not None:
            # Degenerate match (a corridor): no information along its weak direction, a wide sigma there instead.
            e = np.zeros(3)
            e[:2] = match.weak_direction
            proj = np.eye(3) - np.outer(e, e)
            info = proj @ info @ proj
            floor = floor + cfg.degenerate_sigma**2 * np.outer(e, e)
        cov = np.linalg.pinv(info) + floor
        # ICP's (x, y) are the match translation in the reference frame; gtsam's BetweenFactor error is in
        # the frame of the relative pose itself: rotate by its heading.
        c, s = np.cos(match.result.pose[2]), np.sin(match.result.pose[2])
        to_body = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        return np.linalg.inv(to_body @ cov @ to_body.T)

    def _search_window(self, rel_cov: np.ndarray) -> tuple[float, float]:
        """Correlative window (m, deg) for matching two mean nodes: 3 sigma of their relative pose, clipped."""
        cfg = self.config.topology
        s_xy = 3.0 * float(np.sqrt(max(np.linalg.eigvalsh(rel_cov[:2, :2])[-1], 0.0)))
        s_th = 3.0 * float(np.degrees(np.sqrt(max(rel_cov[2, 2], 0.0))))
        return (
            float(np.clip(s_xy, cfg.search_xy_min, cfg.search_xy_max)),
            float(np.clip(s_th, cfg.search_theta_min_deg, cfg.search_theta_max_deg)),
        )

    def _similar(
        self, p: Particle, a: list[int], b: list[int], ma: int, mb: int, *, threshold: float | None = None
    ) -> bool:
        """Whether two regions are one place by the bisection's own similarity: the mean similarity of their
        nodes (up to 12 of each, nearest to ``ma``/``mb``) reaches ``threshold`` (default
        ``merge_adjacent_similarity``)."""
        k = self.config.topology.region_scan_nodes

        def nearest(nodes: list[int], centre: int) -> list[int]:
            d = ((p.est[nodes, :2] - p.est[centre, :2]) ** 2).sum(axis=1)
            return [nodes[int(i)] for i in np.argsort(d, kind="stable")[:k]]

        na, nb = nearest(a, ma), nearest(b, mb)
        sim = np.mean([self.evidence.overlap(i, j, p.est) for i in na for j in nb])
        return bool(sim >= (self.config.topology.merge_adjacent_similarity if threshold is None else threshold))

    @staticmethod
    def _summed_cov(p: Particle, a: int, b: int) -> np.ndarray:
        """Σ_a + Σ_b of the two nodes' map-frame marginals: an over-estimate of their relative uncertainty
        that also covers odometry more wrong than its noise model (registered edges are over-confident)."""
        return p.poses.marginal_covariance(a, frame="world") + p.poses.marginal_covariance(b, frame="world")

    def _edge_ends(self, p: Particle, ri: int, rj: int, mi: int) -> tuple[int, int]:
        """The nodes of R_i and R_j between which eq. 8-9 measure the distance: ``mi`` and R_j's anchor
        (:meth:`_anchor_node`), or with ``edge_distance = "nearest_pair"`` the two regions' closest nodes
        (a revisit may touch an earlier region far from both regions' centres)."""
        if self.config.topology.edge_distance != "nearest_pair":
            return mi, self._anchor_node(p, rj, mi)
        a, b = p.topology.members[ri], p.topology.members[rj]
        d = ((p.est[a, None, :2] - p.est[None, b, :2]) ** 2).sum(axis=2)
        i, j = np.unravel_index(int(np.argmin(d)), d.shape)
        return a[int(i)], b[int(j)]

    def _anchor_node(self, p: Particle, rj: int, mi: int) -> int:
        """R_j's end of a proposed edge from R_i (mean node ``mi``): R_j's mean node (the paper, eq. 8-9), or
        with ``edge_distance = "nearest_node"`` R_j's node nearest to ``mi`` (a revisit covers part of a
        long region, whose mean node may lie far from it)."""
        members = p.topology.members[rj]
        if self.config.topology.edge_distance == "mean_nodes":
            return p.topology.mean_node(rj, p.est)
        d = ((p.est[members, :2] - p.est[mi, :2]) ** 2).sum(axis=1)
        return members[int(np.argmin(d))]

    def _append_estimate(self, p: Particle, k: int) -> None:
        if k % self.config.topology.refresh_every == 0 or len(p.est) != k:
            self._refresh_estimates(p)
            return
        if self.config.pose_graph.batch_odometry:
            # The odometry prediction compose(est[k-1], rel), the node's initial value: what iSAM2 returns for a
            # chain extension, without the update (the buffer is handed over when the graph is next read).
            p.est = np.vstack([p.est, p.poses.initial[k]])
            return
        p.est = np.vstack([p.est, p.poses.latest_estimate(k)])

    @staticmethod
    def _refresh_estimates(p: Particle) -> None:
        p.est = p.poses.estimate_array()

    def _normalise_and_resample(self) -> None:
        w = normalise_log_weights([p.log_weight for p in self.particles])
        ess = effective_sample_size(w)
        self.ess_history.append(ess)
        n = len(self.particles)
        if ess >= self.config.particles.resample_ess_fraction * n:
            lw = np.log(w)
            for p, v in zip(self.particles, lw):
                p.log_weight = float(v)
            return
        picks = systematic_resample(w, rng=self.rng)
        if self.trace:
            self.trace.emit(Resampled(parents=tuple(picks.tolist()), ess=float(ess)))
        used: set[int] = set()
        new: list[Particle] = []
        for slot, i in enumerate(picks.tolist()):
            src = self.particles[i]
            child = src.copy(new_id=slot, share_poses=self.config.particles.share_pose_graphs) if i in used else src
            used.add(i)
            child.id = slot
            child.log_weight = -np.log(n)
            new.append(child)
        self.particles = new
        self.resamples += 1

    # -- results -----------------------------------------------------------------------------
    def weights(self) -> np.ndarray:
        return normalise_log_weights([p.log_weight for p in self.particles])

    def ml_particle(self) -> Particle:
        """Highest cumulative log-weight; ties to the lowest id (the contract)."""
        return max(self.particles, key=lambda p: (p.cumulative, -p.id))

    def belief(self) -> ParticleBelief:
        """Queries over every particle, weighted by :meth:`weights`: hypotheses, marginals, where is X
        (:mod:`mapping.uncertainty`)."""
        return ParticleBelief(self)
