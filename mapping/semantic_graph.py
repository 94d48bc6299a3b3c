"""The semantic-graph mapper: Algorithm 1 of Hemachandra et al. (ICRA 2014) as one short loop.

For every new node, each particle P = {G, X, S, w} (eq. 3-4, :mod:`mapping.filter.particle`):

1. employs the proposal distribution to propagate its graph sample: the node joins the current region and the
   pose graph through its odometry edge (G_t^-, :mod:`mapping.filter.proposal`), then

   a) region allocation: the current region is bisected with the probability of eq. 6
      (:mod:`mapping.filter.regions`);
   b) region edges: when a region R_i was created, edges to other regions are sampled from the spatial-semantic
      prior (eq. 7-11, :mod:`mapping.filter.edges`) and kept when the two regions' scans match, as pose-graph
      constraints (:mod:`mapping.filter.closures`);
   c) merge: R_i joins a connected region whose laser points explain it (§IV-A.3, :mod:`mapping.filter.merge`);

2. updates the Gaussian over node poses given the topology (eq. 12, iSAM2: :mod:`mapping.filter.metric`);
3. updates its semantic layer (§IV-C, :mod:`mapping.semantic_layer`) with the topology's changes, the appearance
   observations and the language;
4. re-weights by the laser likelihood of the new scan (§IV-D, :mod:`mapping.filter.weights`);

then the weights are normalised and the particles resampled when the effective sample size falls below half the
count. Everything random draws from one seeded generator, so a run is exactly reproducible. Work that does not
depend on the particle (node scans, overlap values, bisections of one node set, region matches from one initial
guess) is shared through :class:`~mapping.filter.shared_evidence.SharedEvidence`.

Collaborators are declared at construction: the semantic layer factory, the narration that grounds utterances
(:class:`Narrator`, by default :class:`~mapping.language.grounding.Narration` when language is on) and the
observers that watch each step (:mod:`mapping.trace`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from mapping.candidate_regions import candidate_free_space
from mapping.config import SemmapConfig
from mapping.corrections import Corrections
from mapping.events import (
    AnyEvent, AppearanceEvent, CorrectionEvent, CorrectionWithdrawEvent, ImageEvent, OdometryEvent, ScanEvent,
    UtteranceEvent, WithdrawEvent, withdraw_state,
)  # fmt: skip
from mapping.filter.closure_sharing import holds_pair, share_closures
from mapping.filter.closures import ClosureCheck
from mapping.filter.corridor_doors import corridor_doors, entered_from, hall_doors
from mapping.filter.covisible_merge import merge_covisible
from mapping.filter.edges import EdgeProposals, proposes_from_current
from mapping.filter.final_refine import refine as refine_locally
from mapping.filter.merge import RegionMerge
from mapping.filter.ml_ties import adopt_tied_majority
from mapping.filter.nodes import Node, NodeBuilder
from mapping.filter.particle import Particle
from mapping.filter.peeks import split_peeks
from mapping.filter.pose_graph import PoseGraph
from mapping.filter.proposal import add_node
from mapping.filter.regions import bisect_region, fixed_region
from mapping.filter.revisit_agreement import weigh_revisits_agreeing
from mapping.filter.revisit_weight import weigh_revisits
from mapping.filter.shared_proposals import shared_offers, shared_round
from mapping.filter.shared_evidence import SharedEvidence
from mapping.filter.topology import Topology
from mapping.filter.weights import (
    map_scores, normalise_and_resample, normalise_log_weights, rescore_after_finish, reweigh,
)
from mapping.geometry import between
from mapping.language.grounding import Narration
from mapping.odometry import ScanPoser
from mapping.semantic_layer import SemanticLayer
from mapping.semantics.builtin import SceneClassifiers, observe_builtin, semantic_layer_factory, wants_builtin
from mapping.semantics.region_extent import scan_extent
from mapping.snapshot import HistoryRecorder, MapSnapshot, build_snapshot
from mapping.trace import ClosureShared, MapperObserver, NodeAdded, ProposalRoundDone, Trace
from mapping.uncertainty import ParticleBelief

SemanticsFactory = Callable[[], SemanticLayer]


class Narrator(Protocol):
    """What the mapper asks of its narration (§IV-C.2): ground an utterance in every particle, take one back,
    ground the live ones again on the final map. :class:`~mapping.language.grounding.Narration` is one."""

    @property
    def heard(self) -> Mapping[str, object]:
        """Utterance key → what was heard under it (grounded utterances only)."""
        ...

    @property
    def parses(self) -> Mapping[str, object]:
        """Utterance key → its parse (every utterance heard, grounded or not)."""
        ...

    def parse(self, key: str, text: str) -> object: ...

    def hear(self, particles: list[Particle], text: str, *, node: int, key: str | None = None,
             offset: NDArray[np.float64] | None = None) -> object: ...

    def withdraw(self, particles: list[Particle], key: str) -> None: ...

    def reground(self, particles: list[Particle]) -> None: ...


class SemanticGraphMapper:
    """Feed tour events with :meth:`push` (or :meth:`run`); read particles, nodes and the ML particle.

    ``semantics`` makes each particle's semantic layer (default: from ``config.semantics``); ``narration`` grounds
    the utterances (default: a :class:`Narration` with ``config.language`` and the observers when
    ``language.enabled``, else none); ``observers`` are called with each step's :mod:`mapping.trace` event;
    ``withdrawn_corrections`` are the corrections of the stream its log undoes later (skipped: :mod:`mapping.corrections`).
    """

    def __init__(
        self,
        config: SemmapConfig | None = None,
        *,
        semantics: SemanticsFactory | None = None,
        narration: Narrator | None = None,
        observers: Sequence[MapperObserver] = (),
        withdrawn_corrections: Iterable[int] = (),
    ) -> None:
        self.config = config or SemmapConfig()
        if self.config.nodes.odometry_delay_auto:  # estimated from the whole log before mapping (map_path)
            raise ValueError("nodes.odometry_delay_auto needs the whole log first: map it with "
                             "mapping.pipeline.map_path (or set nodes.odometry_delay_s, e.g. from "
                             "mapping.odometry_delay.estimate_log_delay)")
        self.trace = Trace(observers)
        self.evidence = SharedEvidence(self.config)
        if narration is None and self.config.language.enabled:
            narration = Narration(self.config.language, trace=self.trace, free_space=candidate_free_space(
                self.config, self.evidence.nodes))
        self.narration: Narrator | None = narration
        self.rng = np.random.default_rng(self.config.particles.seed)
        self._edges = EdgeProposals(self.config, self.evidence, self.trace)  # step 1b, proposals
        self._closures = ClosureCheck(self.config, self.evidence, self.trace)  # step 1b, scan-match check
        self._merger = RegionMerge(self.config, self.evidence, self.trace)  # step 1c
        self._poser = ScanPoser(delay_s=self.config.nodes.odometry_delay_s)
        self._builder = NodeBuilder(spacing=self.config.nodes.spacing)
        factory = semantics or semantic_layer_factory(self.config.semantics)
        self.scene = SceneClassifiers.from_config(self.config.semantics)  # built-in laser/camera classifiers
        self.particles = [
            Particle(id=i, topology=Topology(), poses=PoseGraph(config=self.config.pose_graph), semantics=factory())
            for i in range(self.config.particles.count)
        ]
        self.utterances: list[tuple[UtteranceEvent, int]] = []  # (event, node at that time), for §IV-C.2
        self.withdrawn: dict[int, WithdrawEvent] = {}  # utterance index → the event that took it back
        self.corrections = Corrections(withdrawn_corrections)
        self._pending_appearance: list[AppearanceEvent] = []
        self.resamples = 0
        self.ess_history: list[float] = []
        self._step_closures: list[tuple[int, int]] = []  # weights.revisit_closures: this step's accepted closures
        #: closures.share_agreeing_chi2: this step's accepted closures (holder slot, node a, node b, asserted pose)
        self._step_accepted: list[tuple[int, int, int, np.ndarray]] = []
        self._closed = False
        self._version = 0  # bumped when the particles may have changed: the snapshot reads them once per version
        self._snapshot: MapSnapshot | None = None
        self.history = HistoryRecorder()  # the ML particle after each node (the snapshot's ``history``)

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
            key = f"utterance:{len(self.utterances) - 1}"
            if self.narration is not None:
                self.narration.parse(key, event.text)  # once, here: grounding and the snapshot read this parse
            if self.narration is not None and self.nodes:  # §IV-C.2: ground into every particle
                self.narration.hear(self.particles, event.text, node=len(self.nodes) - 1,
                                    key=key, offset=self._since_node(event.t))
        elif isinstance(event, WithdrawEvent):
            self._withdraw(event)
        elif isinstance(event, (CorrectionEvent, CorrectionWithdrawEvent)):
            self.corrections.push(self.particles, event, len(self.nodes))
        elif isinstance(event, ImageEvent):
            probs = self.scene.camera(event) if self.nodes else None
            for p in self.particles if probs is not None else ():
                observe_builtin(p.semantics, self.nodes[-1].id, "camera", probs)
        if made or not isinstance(event, (OdometryEvent, ScanEvent)):  # a scan between nodes changes no particle
            self._version += 1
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
        state = withdraw_state(k, heard=len(self.utterances), withdrawn=self.withdrawn)
        if state != "live":
            why = "was withdrawn already" if state == "withdrawn" else f"is not one of the {len(self.utterances)} heard"
            raise ValueError(f"withdraw: utterance {k} {why}")
        self.withdrawn[k] = event
        if self.narration is not None and f"utterance:{k}" in self.narration.heard:  # grounded (after a node)
            self.narration.withdraw(self.particles, f"utterance:{k}")

    def finish(self) -> None:
        """End of the stream: scans still waiting for odometry take the latest reading, and the current
        region is closed as if the robot had left it (its edges proposed and merge tested), so that a tour
        ending where it started is not scored on a region the filter never got to close; with
        ``finish_proposals`` (default "edges", beyond the paper) every other region then draws its edges once more;
        with ``merge.uniform_hall`` (beyond the paper) one hall's pieces merge (:meth:`RegionMerge.merge_halls`);
        with ``merge.covisible_space`` (beyond the paper) the pieces of one walled space merge (``merge_covisible``);
        with ``regions.peek_regions`` (beyond the paper) a node only peeked into gets its region (``split_peeks``);
        with ``pose_graph.finish_local_radius`` (beyond the paper) the exported particle's nodes are matched to their
        nearest earlier nodes and its graph re-solved (:mod:`mapping.filter.final_refine`); last, the tour's
        allocentric utterances are grounded again on the final map."""
        self._version += 1
        for scan, odom in self._poser.flush():
            self._take_scan(scan, odom)
        if self._closed or not self.nodes or self.config.regions.baseline == "fixed":
            return
        self._closed = True
        # weights.finish_rescore: the round's closures enter the weight as the change of the map's laser likelihood.
        before = map_scores(self.particles, evidence=self.evidence) if self.config.weights.finish_rescore else None
        for p in self.particles:
            self._connect(p, p.topology.current_region, merge=True, exclude_current=False)
        final = self.config.edges.finish_proposals
        for p in self.particles if final != "current" else ():
            # Every other region draws its edges once more on the final estimate (a revisit whose edge was
            # not drawn, or whose match failed from a worse estimate, gets a second chance). After the default
            # round of every particle, so with "edges" the maps only gain edges.
            for ri in p.topology.regions():
                if ri in p.topology.members and ri != p.topology.current_region:
                    self._connect(p, ri, merge=final == "merge", exclude_current=False)
        self._share_proposals()  # closures.share_proposals_chi2: the finish round's long closures too
        halls = self._merger if not self.config.doorways.corridor_hall_merge else RegionMerge(
            corridor_doors(self.config, self.evidence.similarity.passages), self.evidence, self.trace)
        for p in self.particles if self.config.merge.uniform_hall is not None else ():
            halls.merge_halls(p)  # beyond the paper: one hall's pieces (merge.uniform_hall; doorways.corridor_*)
        for p in self.particles if self.config.merge.covisible_space is not None else ():
            merge_covisible(p, config=self.config, evidence=self.evidence, trace=self.trace)  # merge.covisible_space
        for p in self.particles if self.config.regions.peek_regions else ():
            split_peeks(p, config=self.config, evidence=self.evidence, trace=self.trace)  # regions.peek_regions
        self.corrections.enforce(self.particles)
        self._weigh_revisits()
        if before is not None:
            rescore_after_finish(self.particles, before, evidence=self.evidence, trace=self.trace)
        if self.config.particles.ml_ties_shared_map:  # beyond the paper: tied particles take the map most hold
            self.particles = adopt_tied_majority(self.particles, share_poses=self.config.particles.share_pose_graphs)
        self._normalise_and_resample()
        if self.config.pose_graph.finish_local_radius is not None:  # beyond the paper: the exported particle's
            refine_locally(self.ml_particle(), self.evidence.store, self.config)  # revisits tied node by node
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
        """One pass of Algorithm 1 for a new node: every particle's steps 1-4, then normalise and resample."""
        if self.trace:
            self.trace.emit(NodeAdded(node=node.id, t=node.t))
        # 3. (laser appearance) The built-in laser scene classifier: once per node, the same output for every
        # particle, observed before the proposal (the semantic prior of 1b reads it); skipped once the tour's own
        # laser appearance events replaced it (tour-log contract, docs/semantic-layer.md).
        out = self.scene.laser(node) if wants_builtin(self.particles[0].semantics, "laser") else None
        for p in self.particles if out is not None else ():
            observe_builtin(p.semantics, node.id, "laser", out.probs, out.confusion)
        extent = self._extent(node)
        for p in self.particles if extent is not None else ():
            p.semantics.observe_extent(node.id, extent)  # type: ignore[attr-defined]
        # The node's odometry position for the decaying appearance correlation (semantics.appearance_correlation_
        # length, docs/semantic-layer.md; the same for every particle: in a room's few metres the drift is small).
        if self.particles[0].semantics.appearance_correlation_length is not None:
            x, y = float(node.odom[0]), float(node.odom[1])
            for p in self.particles:
                p.semantics.observe_position(node.id, x, y)  # type: ignore[attr-defined]
        for p in self.particles:
            self._step(p, node)
        self._share_closures()
        self._share_proposals()
        self._weigh_revisits()
        if node.id == 0:
            for ev in self._pending_appearance:
                self._observe(ev, 0)
            self._pending_appearance.clear()
        self.corrections.enforce(self.particles)  # a person's merge, split, not_same hold after every step
        # Normalize weights and resample if needed.
        self._normalise_and_resample()
        ml = self.ml_particle()
        self.history.record(ml, float(self.weights()[self.particles.index(ml)]))

    def _extent(self, node: Node) -> float | None:
        """The node's scan extent for the region extent cue (``semantics.region_extent_cue``; None when off)."""
        cue = self.particles[0].semantics.region_extent_cue
        if cue is None:
            return None
        scan = node.scan
        return scan_extent(scan.ranges, scan.angle_increment, scan.range_min, cue.clip)

    def _step(self, p: Particle, node: Node) -> None:
        """Steps 1-4 of Algorithm 1 for particle ``p`` and the new node."""
        k = node.id
        if self.config.regions.baseline == "fixed":  # the old framework: fixed-size sequential regions, no merges
            new_region = fixed_region(p, k, self.config.regions)
            add_node(p, k, region=new_region, config=self.config, evidence=self.evidence)
            if new_region is not None and k > 0:
                self._connect(p, p.topology.region_of[k - 1], merge=False)
        else:
            # 1. Proposal: the node joins the current region and the pose graph (odometry edge): G_t^-.
            region = add_node(p, k, region=None, config=self.config, evidence=self.evidence)
            # 1a. Sample region allocation: probabilistic bisection of the current region (eq. 6).
            passages = self.evidence.similarity.passages
            allocation = corridor_doors(self.config, passages)
            if allocation.doorways.hall_ratio is not None:  # doorways.hall_ratio: the hall a door opens from
                allocation = hall_doors(allocation, passages, entered_from(p, region))
            created = bisect_region(p, region, config=allocation, evidence=self.evidence, rng=self.rng,
                                    trace=self.trace)  # fmt: skip
            if created is not None:
                # 1b-1c. Region edges from the new region R_i, then merges.
                self._connect(p, created, merge=True)
            elif proposes_from_current(p, region, self.config.edges):
                # Beyond the paper: a region that keeps growing (a long corridor) also proposes edges from
                # itself, so loop closures do not wait for the next split (edges.current_proposals_every).
                self._connect(p, region, merge=False, exclude_current=False)
        # 2. Update the poses: done as the node (1) and each round's closures (1b) entered the iSAM2 graph.
        # 3. Update the semantic layer: it followed each change of the topology above (observations: push).
        # 4. Weight by the laser likelihood of the new scan.
        reweigh(p, k, evidence=self.evidence, trace=self.trace)

    def _connect(self, p: Particle, ri: int, *, merge: bool, exclude_current: bool = True) -> None:
        """Steps 1b-1c for region R_i: sample its edges, verify them by scan matching, merge."""
        # 1b. Sample region edges from the spatial-semantic prior (eq. 7-11) ...
        rnd = self._edges.propose(p, ri, rng=self.rng, exclude_current=exclude_current, merge=merge,
                                  at_finish=self._closed)  # fmt: skip
        # ... kept when the regions' scans match, as pose-graph constraints; 2. metric update after closures.
        accepted = self._closures.verify(p, rnd, self.particles, at_finish=self._closed)
        if self.config.weights.revisit_closures:  # beyond the paper: the step's closures, weighed after step 4
            self._step_closures += [(a.match.ref_node, a.match.cur_node) for a in accepted]
        if (self.config.closures.share_agreeing_chi2 is not None and not self._closed) or (
                self.config.weights.revisit_agreeing_chi2 is not None
                or self.config.closures.share_proposals_chi2 is not None):
            self._step_accepted += [(p.id, a.match.ref_node, a.match.cur_node, np.asarray(a.match.result.pose))
                                    for a in accepted]  # fmt: skip
        if merge:
            # 1c. Merge newly connected regions.
            self._merger.merge(p, rnd, accepted)
        if self.trace:
            self.trace.emit(ProposalRoundDone(particle=p.id, region=ri))

    def _share_closures(self) -> None:
        """``closures.share_agreeing_chi2`` (beyond the paper): the step's long closures join the graphs of the particles
        whose estimates already agree with them (:mod:`mapping.filter.closure_sharing`)."""
        threshold = self.config.closures.share_agreeing_chi2
        if self._step_accepted and threshold is not None:
            share_closures(self.particles, self._step_accepted, threshold=threshold,
                           min_gap=self.config.weights.revisit_min_gap, trace=self.trace)  # fmt: skip

    def _share_proposals(self) -> None:
        """``closures.share_proposals_chi2`` (beyond the paper): each of the step's long closures is proposed to the
        particles whose estimates already agree with it, which verify it in a round of their own, merge included
        (:mod:`mapping.filter.shared_proposals`)."""
        threshold = self.config.closures.share_proposals_chi2
        if threshold is None or not self._step_accepted:
            return
        offers = shared_offers(self.particles, self._step_accepted, threshold=threshold,
                               min_gap=self.config.weights.revisit_min_gap)  # fmt: skip
        for i, holder, lo, hi, chi2 in offers:
            p = self.particles[i]
            ri, rj = p.topology.region_of[hi], p.topology.region_of[lo]
            if holds_pair(p, lo, hi) or ri == rj or rj in p.topology.neighbours(ri):
                continue  # an earlier offer's round already tied the two places
            rnd = shared_round(p, lo, hi, window=self.config.search_window, at_finish=self._closed, trace=self.trace)
            accepted = self._closures.verify(p, rnd, self.particles, at_finish=self._closed)
            if self.config.weights.revisit_closures:
                self._step_closures += [(a.match.ref_node, a.match.cur_node) for a in accepted]
            self._merger.merge(p, rnd, accepted)
            if self.trace:
                if accepted:
                    self.trace.emit(ClosureShared(particle=i, holder=holder, ref_node=lo, cur_node=hi, chi2=chi2))
                self.trace.emit(ProposalRoundDone(particle=p.id, region=rnd.region))

    def _weigh_revisits(self) -> None:
        """``weights.revisit_closures`` (beyond the paper): the step's long closures score every particle's map of the
        revisited place (:mod:`mapping.filter.revisit_weight`); with ``weights.revisit_agreeing_chi2`` a particle that
        agrees with a closure it never drew scores the revisit as the match places it
        (:mod:`mapping.filter.revisit_agreement`)."""
        agreeing = self.config.weights.revisit_agreeing_chi2
        if self._step_closures and agreeing is not None:
            weigh_revisits_agreeing(self.particles, self._step_closures, self._step_accepted,
                                    store=self.evidence.store, config=self.config.weights, threshold=agreeing,
                                    trace=self.trace)  # fmt: skip
            self._step_closures = []
        elif self._step_closures:
            weigh_revisits(self.particles, self._step_closures, store=self.evidence.store,
                           config=self.config.weights, trace=self.trace)  # fmt: skip
            self._step_closures = []
        self._step_accepted = []

    def _normalise_and_resample(self) -> None:
        new, ess = normalise_and_resample(self.particles, config=self.config.particles, rng=self.rng, trace=self.trace)
        self.ess_history.append(ess)
        if new is not None:
            self.particles = new
            self.resamples += 1

    # -- results -----------------------------------------------------------------------------
    def weights(self) -> np.ndarray:
        return normalise_log_weights([p.log_weight for p in self.particles])

    def size(self) -> tuple[int, int]:
        """(nodes, regions of the ML particle): the status after each burst, without building a snapshot (a
        snapshot after an appearance event costs ~4 ms, ``benchmarks/results/snapshot_cost.md``)."""
        return len(self.nodes), (len(self.ml_particle().topology.members) if self.nodes else 0)

    def snapshot(self) -> MapSnapshot:
        """The map as an immutable read model (:mod:`mapping.snapshot`), built at most once per mapper step."""
        snap = self._snapshot
        if snap is None or snap.version != self._version or snap.scans.count != len(self.evidence.store.scan_t):
            self._snapshot = build_snapshot(self, version=self._version, previous=snap)
        return self._snapshot

    def ml_particle(self) -> Particle:
        """Highest cumulative log-weight; ties to the lowest id (the contract)."""
        return max(self.particles, key=lambda p: (p.cumulative, -p.id))

    def belief(self) -> ParticleBelief:
        """Queries over every particle, weighted by :meth:`weights`: hypotheses, marginals, where is X
        (:mod:`mapping.uncertainty`)."""
        return ParticleBelief(self)
