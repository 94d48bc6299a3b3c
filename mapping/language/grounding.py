"""Grounding parsed narration into each particle's semantic layer (ICRA 2014 §IV-C.2, §V-E).

* **Egocentric** ("this is the kitchen"): one label observation λ_k on the region of the node where the
  words were said, P(Φ_k = 1) = 0.8 (paper), through the layer's co-occurrence factor.
* **Said after leaving** (``egocentric_lag_m``, not in the paper; issue 19): when a place the robot left within a few
  metres of path fits the word better than the node where it was said, the clause is about one of the two, weighed
  by fit (:func:`egocentric_referents`): a lagging guide's "this is the kitchen" in the corridor labels the kitchen.
* **Allocentric** ("the lounge is down the hall"): for every candidate landmark region R_l a weight
  w(R_l) = Σ_v P(Λ_l = v) · P(λ_l | Λ = v) — the probability of hearing the landmark word from that
  region's label marginal, which carries its appearance-inferred category, so a never-labelled hall is
  still found (§V-E, Fig. 8). For every candidate referent region R_f the relation models give
  p(rel | R_f, R_l, robot pose); landmarks are marginalised, Φ(R_f) = Σ_l w_l p_l(R_f) / Σ_l w_l, and
  (optionally weighted by P(hear the figure word | R_f), config ``referent_prior``, not in the paper)
  the referent's correspondence is P(Φ = 1) = ρ · Φ(R_f) / (Σ_g Φ(R_g) + ν): ρ the egocentric 0.8 as
  a ceiling, ν the mass kept for a referent not in the map yet (the paper's future-work case). Each
  kept referent gets a label factor on its mean node. Pruning (config ``language``): landmarks below
  ``landmark_keep`` × the best weight and beyond ``radius`` are dropped, at most ``max_figures``
  referents receive a factor.
* **Abstention** (``abstain_below``, not in the paper; issue 19): an allocentric clause whose best candidate has
  P(Φ = 1) below the floor (an ambiguous landmark, many equal fits, a poor best fit: the map cannot single out the
  referent) attaches nothing and is reported ``skipped = "ambiguous"``. Spreading it instead gives each of n
  candidates ρ ≈ 0.8/n, and because the factor's uninformative branch is 1/L over L labels, even ρ ≈ 0.2 raises a
  region's belief in the word by half or more: an ambiguous clause pushed every wrong candidate.
* **Keep the leader** (``abstain_keep_lead``, off; not in the paper; issue 19): a clause the abstention would skip
  still attaches its single likeliest mapped candidate, of unchanged P(Φ = 1), when that candidate's P(Φ = 1) is at
  least ``abstain_keep_lead`` times every other candidate's: the map singles the referent out, only ν and weak
  competitors keep its P(Φ = 1) below the floor. The other candidates get nothing, as with the abstention.
* **Landmarks near the robot** (``landmark_proximity``, off; not in the paper; issue 19): the landmark weight
  w(R_l) is multiplied by exp(−(d_l/σ)²), d_l the robot's distance to R_l's nearest node when the words were said, so
  a landmark word that names many rooms of the building weighs the look-alike regions near the robot first.
* **The visit** (``egocentric_visit_m``, off; not in the paper; :mod:`mapping.language.visit`): an egocentric
  label is about the run of same-kind nodes around the node where it was said; each region holding some of them gets
  ρ times its share, and the final re-grounding grounds egocentric utterances too.
* **Posterior support** (``posterior_support``, off; not in the paper; :mod:`mapping.language.support`): the
  abstention is judged per candidate on P(referent = f | every candidate's belief, f's own included); only candidates
  at or above ``abstain_below`` keep their factor (of unchanged ρ_f), and the clause abstains when none does.
* **Candidate regions** (``candidate_regions``, off; not in the paper, which grounds to regions only): rooms the
  laser saw through a door but the robot never entered (:mod:`mapping.candidate_regions`) are referent candidates
  beside the mapped regions, sharing the clause's mass with them and with ν. They have no node, so their P(Φ = 1)
  is reported (``ClauseGrounding.candidates``), not attached; once the robot enters the room, re-grounding labels
  its region.
* **Robot as figure** ("we are next to the kitchen"): the landmark's word is grounded instead, with the
  roles swapped (the current region as landmark) — exact for the symmetric relations, an approximation
  for the others (stated deviation).
* **Retraction and re-grounding**: all factors of one utterance share a key; :meth:`Narration.withdraw`
  retracts it in every particle, which restores the marginals exactly (the layer recomputes from what
  remains). A factor sits on a node, so splits and merges carry it with that node's region; because
  regions seen after an allocentric utterance may be its true referent, each new utterance re-grounds
  the earlier allocentric ones (retract, then ground on the current topology and poses).
* **Identical particles** (resampled copies that have not diverged) are grounded once: the first of each group
  of equal pose estimates, topology and ``state_token()`` is grounded and its label factors are replayed, in
  order, on the others (``LanguageConfig.dedupe_grounding``; the same factors and groundings bit for bit).
* **Observers**: with a :class:`~mapping.trace.Trace`, each clause grounded reports a
  :class:`~mapping.trace.ClauseGroundingStarted` before its factors are attached, an allocentric one its
  relation scores (:class:`~mapping.trace.ReferentsScored`), and a :class:`~mapping.trace.ClauseGrounded` after.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from mapping.candidate_regions import CandidateRegion, FreeSpace
from mapping.config import LanguageConfig
from mapping.geometry import compose
from mapping.language.labels import cooccurrence, resolve_label
from mapping.language.lexicon import PROJECTIVE
from mapping.language.parser import ROBOT, Clause, UtteranceParse, parse_utterance
from mapping.language.relations import (
    CHAIN_LATERAL,
    Figures,
    Shape,
    corridor_chain,
    corridor_likeness,
    corridor_shape,
    score,
)
from mapping.language.support import contradicted, supported
from mapping.language.visit import visit_anchors
from mapping.filter.particle import Particle
from mapping.semantic_layer import SemanticLayer
from mapping.filter.topology import Topology
from mapping.trace import ClauseGrounded, ClauseGroundingStarted, LandmarkCombo, ReferentsScored, Trace

log = logging.getLogger(__name__)
#: One label factor a clause attached: (place label?, node, label, P(Φ = 1)), in the order it was attached.
Attachment = tuple[bool, int, str, float]
#: Relations that still mean something with the robot as landmark when the landmark word is unknown.
_ROBOT_FALLBACK = PROJECTIVE | {"around", "near"}
#: Relations measured along the landmark corridor as a whole (its continuing pieces joined, see relations.py).
_CORRIDOR_RELATIONS = ("down", "at_end_of")
#: Id of the first candidate region used as a landmark (``candidate_landmarks``); the i-th is this − i.
CANDIDATE_LANDMARK = -1_000_000


@dataclass
class ClauseGrounding:
    """What one clause did in one particle: referent regions and their P(Φ = 1), or why nothing."""

    label: str | None
    regions: dict[int, float] = field(default_factory=dict)
    skipped: str | None = None  # unknown_label, no_landmark_candidate, no_referent_candidate, ambiguous
    #: ``candidate_regions``: rooms seen through a door, never entered, and their P(Φ = 1) (no factor: no nodes)
    candidates: list[tuple[CandidateRegion, float]] = field(default_factory=list)
    #: the label word of each entry of ``candidates`` (what the candidate's label belief takes from the clause)
    candidate_labels: list[str] = field(default_factory=list)


def _landmark_weights(p: Particle, regions: list[int], idx: int, co: NDArray[np.float64]) -> NDArray[np.float64]:
    """P(hear the landmark word | R) for each region, from its label marginal (appearance-informed)."""
    return np.array([float(p.semantics.label_distribution(r) @ co[:, idx]) for r in regions])


def _halls(ctx: _Context) -> list[tuple[Shape, float]]:
    """The three most corridor-like of the five likeliest hallways, with P(C = hallway) (for "across from" and,
    "between", measured at the doors); each joined with the pieces that continue it."""
    cats = ctx.p.semantics.categories
    if "hallway" not in cats:
        return []
    hk = cats.index("hallway")
    w = np.array([float(ctx.p.semantics.category_distribution(r)[hk]) for r in ctx.mapped])
    top = [ctx.mapped[i] for i in np.argsort(-w, kind="stable")[:5]]
    scored = sorted(((float(w[ctx.mapped.index(r)]) * corridor_likeness(ctx.shape(r)), r) for r in top), reverse=True)
    return [(ctx.corridor(r), float(w[ctx.mapped.index(r)])) for _, r in scored[:3]]


class _Context:
    """One particle's regions near the robot, flattened for the relation models (built once per utterance).
    ``candidates`` (``candidate_regions``): rooms seen through a door and never entered; those within ``radius``
    follow the mapped regions as referents with ids −1, −2, …. ``landmarks`` (``candidate_landmarks``): such rooms
    as landmark candidates only, ids ``CANDIDATE_LANDMARK`` − i (shapes, no referent: :func:`_landmark_candidates`)."""

    def __init__(self, p: Particle, node: int, cfg: LanguageConfig, offset: NDArray[np.float64] | None = None,
                 candidates: Sequence[CandidateRegion] = (), landmarks: Sequence[CandidateRegion] = ()) -> None:
        topo = p.topology
        self.p = p
        # The robot when the words were said: the latest node's estimate composed with the odometry travelled since
        # (issue 5: "robot pose at utterance time"); the node itself without an offset.
        self.viewer = p.est[node].copy() if offset is None else compose(p.est[node], offset)
        self.current = topo.region_of[node]
        region_of = np.asarray(topo.region_of)
        near = np.linalg.norm(p.est[: len(region_of), :2] - self.viewer[:2], axis=1) <= cfg.radius
        self.mapped = sorted(set(region_of[near].tolist()) | {self.current})
        nodes = [topo.members[r] for r in self.mapped]
        self.xy = {r: p.est[m, :2] for r, m in zip(self.mapped, nodes)}
        self.candidates = [c for c in candidates if np.hypot(*(np.asarray(c.centroid) - self.viewer[:2])) <= cfg.radius]
        self.xy |= {-1 - i: c.points for i, c in enumerate(self.candidates)}
        self.regions = self.mapped + [-1 - i for i in range(len(self.candidates))]
        self.landmarks = [c for c in landmarks if np.hypot(*(np.asarray(c.centroid) - self.viewer[:2])) <= cfg.radius]
        self.xy |= {CANDIDATE_LANDMARK - i: c.points for i, c in enumerate(self.landmarks)}
        self.figures = Figures.of([self.xy[r] for r in self.regions])
        self.ids = np.array(self.regions)
        self._topology = topo
        self._adjacency: set[tuple[int, int]] | None = None
        self._shapes: dict[int, Shape] = {}
        self._chains: dict[int, list[int]] = {}
        self.config = cfg

    def chain(self, r: int) -> list[int]:
        """Regions that continue corridor ``r`` along its axis (:func:`relations.corridor_chain`)."""
        if r not in self._chains:
            hall = self.shape(r)
            # corridor_chain's own lateral test, vectorised over all nodes first: shapes only for the few that pass
            lateral = np.abs((self.figures.xy - hall.centroid) @ hall.normal)
            widest = np.maximum.reduceat(lateral, self.figures.starts[:-1])
            others = [g for g, m in zip(self.regions, widest) if g != r and g >= 0 and m <= CHAIN_LATERAL]
            self._chains[r] = [others[i] for i in corridor_chain(hall, [self.shape(g) for g in others])]
        return self._chains[r]

    def corridor(self, r: int) -> Shape:
        """Region ``r`` with the corridor pieces that continue it (itself when it is no corridor)."""
        return corridor_shape(self.shape(r), [self.shape(g) for g in self.chain(r)])

    def robot_corridor(self) -> tuple[Shape | None, list[int]]:
        """The corridor the robot stands in (its region, continued) and that corridor's regions; None when the
        robot's region is not corridor-like (then "past" falls back to centroids)."""
        if corridor_likeness(self.shape(self.current)) < 0.5:
            return None, []
        return self.corridor(self.current), [self.current, *self.chain(self.current)]

    def shape(self, r: int) -> Shape:
        if r not in self._shapes:
            self._shapes[r] = Shape.of(self.xy[r])
        return self._shapes[r]

    def adjacent(self, r: int) -> NDArray[np.bool_]:
        if self._adjacency is None:
            self._adjacency = self._topology.adjacency(walked_only=self.config.adjacency == "walked")
        return np.array([(min(f, r), max(f, r)) in self._adjacency for f in self.regions])


def _landmark_candidates(ctx: _Context, phrase: str, relation: str, cfg: LanguageConfig,
                         co: NDArray[np.float64], *, keep: float | None = None) -> list[tuple[int | None, float]] | None:
    """[(region or None for the robot, weight)], pruned (below ``keep``, default ``landmark_keep``, × the best);
    ``None`` when the phrase names nothing we know."""
    if phrase == ROBOT:
        return [(None, 1.0)]
    lab = resolve_label(ctx.p.semantics, phrase)
    if lab is None:
        return [(None, 1.0)] if relation in _ROBOT_FALLBACK else None
    w = _landmark_weights(ctx.p, ctx.mapped, lab.index, co)
    ids = list(ctx.mapped)
    seen = room_fit(ctx.p.semantics, lab.index) if ctx.landmarks else None
    if seen is not None:
        # Deviation from the paper (candidate_landmarks, off; docs/language.md): a room seen through its door and
        # never entered is a landmark region R_l too, w(R_l) = Σ_v P(Λ_l = v) P(λ_l | Λ = v) with its label belief
        # that of a place whose appearance is a room (free space beyond a doorway; no node, no factor), so "the
        # study is close to the office" is measured from the office the robot only looked into, not only from the
        # look-alike rooms it entered.
        w = np.concatenate([w, np.full(len(ctx.landmarks), seen)])
        ids += [CANDIDATE_LANDMARK - i for i in range(len(ctx.landmarks))]
    if w.size == 0:
        return []
    if cfg.landmark_proximity is not None:
        # Deviation from the paper (landmark_proximity, off; docs/language.md): the paper weighs a landmark region by
        # its label marginal alone (§IV-C.2), so a word that names many rooms of the building ("the office" among 27)
        # spreads the clause over look-alike regions anywhere within `radius`; a guide names landmarks near them.
        w = w * landmark_nearness(ctx, cfg.landmark_proximity, ids)
    order = np.argsort(-w, kind="stable")[: cfg.max_landmarks]
    ratio = cfg.landmark_keep if keep is None else keep
    kept = [i for i in order if w[i] >= ratio * w[order[0]]]
    return [(ids[i], float(w[i])) for i in kept]


def landmark_nearness(ctx: _Context, sigma: float, ids: Sequence[int] | None = None) -> NDArray[np.float64]:
    """exp(−(d_r/σ)²) for each region r of ``ids`` (default: the mapped regions of ``ctx``), d_r the distance from
    the robot at the utterance (``ctx.viewer``) to r's nearest node (a candidate region's nearest point): the spatial
    prior of ``landmark_proximity`` on which region a landmark word names."""
    d = np.array([float(np.min(np.linalg.norm(ctx.xy[r] - ctx.viewer[:2], axis=1)))
                  for r in (ctx.mapped if ids is None else ids)])
    return np.exp(-((d / sigma) ** 2))


def _landmark_mapped(ctx: _Context, phrase: str, cfg: LanguageConfig, co: NDArray[np.float64]) -> float:
    """P(the landmark phrase names one of the context's regions | the word), against "a place not in the map"
    (a room the robot has not entered). Every region r is a priori as likely as one unmapped place worth
    ``unmapped_landmark_mass`` regions; the word's likelihood is w_r = P(hear it | Λ_r) for a mapped region and
    1/L (chance, its label unknown) for the unmapped one: P = Σ_r w_r / (Σ_r w_r + μ / L). A landmark the map
    labelled (w ≈ 0.5-0.9) is almost surely mapped; "the break room" when no region looks like one is often not,
    and then the clause's geometry, measured from the wrong regions, should move no label much."""
    lab = resolve_label(ctx.p.semantics, phrase)
    if lab is None:
        return 1.0
    total = float(_landmark_weights(ctx.p, ctx.mapped, lab.index, co).sum())
    return total / (total + cfg.unmapped_landmark_mass / len(ctx.p.semantics.labels))


def landmark_combos(lm_sets: list[list[tuple[int | None, float]]], keep: float) -> list[list[tuple[int | None, float]]]:
    """The landmark assignments a clause is marginalised over: each candidate of a one-landmark clause; for two
    landmarks ("between") the pairs of distinct regions, pruned by their joint weight (below ``keep`` × the best
    pair). Pruning each phrase on its own can leave one region that is the best for both words, and no pair."""
    if len(lm_sets) == 1:
        return [[a] for a in lm_sets[0]]
    combos = [[a, b] for a in lm_sets[0] for b in lm_sets[1] if a[0] is None or a[0] != b[0]]
    best = max((a[1] * b[1] for a, b in combos), default=0.0)
    return [c for c in combos if c[0][1] * c[1][1] >= keep * best]


def _referent_scores(ctx: _Context, relation: str, lm_sets: list[list[tuple[int | None, float]]],
                     halls: list[tuple[Shape, float]], *,
                     combos_out: list[LandmarkCombo] | None = None) -> NDArray[np.float64]:
    """Φ(R_f) for every region of the context, landmarks marginalised (pairs of landmarks for "between"); each
    landmark assignment's weight, raw relation scores and never-related mask go to ``combos_out`` when given."""
    total = np.zeros(len(ctx.regions))
    norm = 0.0
    # p(rel | ·) = ε + (1 − ε) score^γ per relation (fitted on held-out tours, see config; γ = 1, ε = 0 = the model)
    gamma = float(ctx.config.relation_sharpness.get(relation, 1.0))
    floor = float(ctx.config.relation_floor.get(relation, 0.0))
    for combo in landmark_combos(lm_sets, ctx.config.landmark_keep):
        weight = float(np.prod([w for _, w in combo]))
        shapes = [None if r is None else ctx.shape(r) for r, _ in combo]
        first = combo[0][0]
        same = np.zeros(len(ctx.regions), bool)
        for r, _ in combo:
            if r is not None:
                same |= ctx.ids == r
        needs_adj = relation in ("next_to", "through")
        adj = ctx.adjacent(first if first is not None else ctx.current) if needs_adj else None
        corridor = None
        if relation in _CORRIDOR_RELATIONS and first is not None:
            pieces = ctx.chain(first)
            same |= np.isin(ctx.ids, pieces)
            corridor = corridor_shape(ctx.shape(first), [ctx.shape(r) for r in pieces])
        robot_corridor = None
        if relation == "past":
            robot_corridor, pieces = ctx.robot_corridor()
            same |= np.isin(ctx.ids, pieces)  # the corridor one walks along is no referent of "past"
        s = score(relation, ctx.figures, shapes, ctx.viewer, adjacent=adj, halls=halls, same=same, corridor=corridor,
                  robot_corridor=robot_corridor, doors=True)
        if combos_out is not None:
            combos_out.append(LandmarkCombo(weight, tuple(map(float, s)), tuple(map(bool, same & (relation != "in")))))
        if gamma != 1.0:
            s = s**gamma
        if floor > 0.0:
            s = np.where(same & (relation != "in"), 0.0, floor + (1.0 - floor) * s)  # still never related to itself
        total += weight * s
        norm += weight
    return total / norm if norm > 0 else total


def _heard(ctx: _Context, idx: int, co: NDArray[np.float64]) -> NDArray[np.float64]:
    """P(hear word ``idx`` | R) for every referent candidate of the context: from the label marginal of a mapped
    region, at chance (a uniform label, Σ_v P(w | v) / L) for a candidate region, whose label nothing has observed."""
    heard = _landmark_weights(ctx.p, ctx.mapped, idx, co)
    if not ctx.candidates:
        return heard
    return np.concatenate([heard, np.full(len(ctx.candidates), float(co[:, idx].mean()))])


def _attach(sem: SemanticLayer, a: Attachment, key: str, record: list[Attachment] | None) -> None:
    """Add label factor ``a`` to ``sem`` under ``key`` (and append it to ``record``)."""
    place, node, label, rho = a
    observe = sem.observe_place_label if place else sem.observe_label
    assert observe is not None  # a place label only where the layer has them (ground_clause)
    observe(node, label, rho, key=key)
    if record is not None:
        record.append(a)


def ground_clause(p: Particle, clause: Clause, *, node: int, key: str, cfg: LanguageConfig,
                  ctx: _Context | None = None, record: list[Attachment] | None = None,
                  trace: Trace | None = None, candidates: Sequence[CandidateRegion] = ()) -> ClauseGrounding:
    """Add one clause's label factors to particle ``p`` (under ``key``) and say where they went; every factor
    is also appended to ``record`` when given; ``trace`` gets the clause's relation scores
    (:class:`~mapping.trace.ReferentsScored`). ``candidates``: rooms seen through a door (used without ``ctx``)."""
    sem = p.semantics
    ctx = ctx or _Context(p, node, cfg, candidates=candidates)
    if clause.relation is None:  # egocentric: the region where the words were said (or the place just left)
        out = ClauseGrounding(label=None)
        for fig in clause.figures:
            lab = resolve_label(sem, fig)
            if lab is None:
                return ClauseGrounding(label=fig, skipped="unknown_label")
            place = cfg.egocentric_place and sem.observe_place_label is not None
            # about the place of the node where it was said (coupled to that node's appearance switch, so a
            # room named from a node the segmentation put in a corridor's region barely moves the corridor)
            referents = egocentric_referents(p, ctx, node, lab.index, cfg)
            if cfg.egocentric_visit_m > 0.0:  # the visit's nodes, split by their regions (mapping/language/visit.py)
                referents = [x for a, r in referents for x in visit_anchors(p, a, r, cfg.egocentric_visit_m,
                                                                             floor=cfg.min_correspondence)]
            for anchor, rho in referents:
                _attach(sem, (place, anchor, lab.label, rho), key, record)
                region = p.topology.region_of[anchor]
                out.regions[region] = max(out.regions.get(region, 0.0), rho)
            out.label = lab.label
            if not referents:
                return ClauseGrounding(label=lab.label, skipped="ambiguous")
        return out
    terms = allocentric_terms(p, clause, ctx=ctx, cfg=cfg, detail=bool(trace))
    if trace and terms.relation_phi is not None:
        trace.emit(ReferentsScored(
            particle=p.id, key=key, node=node, relation=str(clause.relation), regions=tuple(terms.regions),
            current=ctx.current, exclude_current=terms.exclude_current, viewer=tuple(map(float, ctx.viewer)),
            centroids=tuple(tuple(map(float, c)) for c in ctx.figures.centroids), combos=tuple(terms.combos),
            phi=tuple(map(float, terms.relation_phi)),
        ))  # fmt: skip
    if terms.skipped is not None:
        return ClauseGrounding(label=terms.label, skipped=terms.skipped)
    out = ClauseGrounding(label=terms.label)
    anchors: dict[int, int] = {}
    mapped = len(ctx.mapped)
    for lab, rho_all in zip(terms.labels, terms.rho):
        # Candidate regions have no node for a factor: their mass is only reported (deviation, docs/language.md).
        kept = [(c, float(r)) for c, r in zip(ctx.candidates, rho_all[mapped:]) if r >= cfg.min_correspondence]
        out.candidates += kept
        out.candidate_labels += [lab] * len(kept)
        rho = rho_all[:mapped]
        if terms.candidates_only:
            continue
        for i in np.argsort(-rho, kind="stable")[: cfg.max_figures]:
            if rho[i] < cfg.min_correspondence or rho[i] <= 0.0:
                break
            region = terms.regions[int(i)]
            if region not in anchors:
                anchors[region] = p.topology.mean_node(region, p.est)
            _attach(sem, (False, anchors[region], lab, float(rho[i])), key, record)
            out.regions[region] = max(out.regions.get(region, 0.0), float(rho[i]))
    return out


def node_fit(sem: SemanticLayer, node: int, label_index: int) -> float | None:
    """P(hear label ``label_index`` | the place seen at ``node``) = Σ_c P(c | a_n) P(w | c): the node's own classifier
    outputs a_n (not its region's belief, which may hold a room and the corridor beside it in one region) and the
    category's label prior. None when the layer keeps no per-node appearance (:class:`UniformSemantics`)."""
    model, evidence = sem.model, sem.node_evidence
    if model is None or evidence is None:
        return None
    e = np.asarray(evidence(node), np.float64)
    post = model.prior * (model.appearance_table @ np.exp(e - e.max()))
    heard = model.label_table @ cooccurrence(sem)[:, label_index]
    return float(post @ heard / post.sum())


def room_fit(sem: SemanticLayer, label_index: int) -> float | None:
    """P(hear label ``label_index`` | a room seen through its door) = Σ_c P(c | a = room) P(w | c), P(c | a = room) ∝
    P(c) P(a = room | c): the category prior and the appearance factor given the model's ``room`` appearance class,
    the one thing known of free space beyond a doorway (``candidate_landmarks``). None when the layer has no model
    or its model no ``room`` class."""
    model = sem.model
    if model is None or "room" not in model.appearance_classes:
        return None
    post = model.prior * model.appearance_table[:, model.appearance_classes.index("room")]
    heard = model.label_table @ cooccurrence(sem)[:, label_index]
    return float(post @ heard / post.sum())


def egocentric_referents(p: Particle, ctx: _Context, node: int, label_index: int,
                         cfg: LanguageConfig) -> list[tuple[int, float]]:
    """(anchor node, P(Φ = 1)) of an egocentric clause said at ``node``: the paper's [(node, ρ)], unless a place the
    robot left within ``egocentric_lag_m`` metres of path (another region, or nodes the classifier calls another
    kind of place) fits the word better than the node itself.

    Deviation from the paper (issue 19 item 4; docs/language.md, "Said after leaving"): a guide (or a speech
    pipeline) that lags says "this is the kitchen" a few seconds after the robot left the kitchen, and the paper's
    grounding labels the corridor node it is said at. The referent is then either the current place n or the best
    fitting node m of the place just left, a priori 1 − β and β (``egocentric_lag_prior``), each weighed by how well
    it fits the word (:func:`node_fit`): P(m) = β ℓ_m / (β ℓ_m + (1 − β) ℓ_n), ρ_m = ρ P(m), ρ_n = ρ (1 − P(m)). A
    share below ``abstain_below`` (or ``min_correspondence``) is not attached, as for an allocentric clause, so a
    corridor node that cannot be a "kitchen" gets nothing; when the two fit alike both keep half (spread)."""
    rho = cfg.egocentric_correspondence
    if cfg.egocentric_lag_m <= 0.0:
        return [(node, rho)]
    fit_n = node_fit(p.semantics, node, label_index)
    if fit_n is None:
        return [(node, rho)]
    region_of = p.topology.region_of

    def kind(i: int) -> int:
        return int(np.argmax(p.semantics.node_evidence(i)))  # type: ignore[attr-defined]

    here = (region_of[node], kind(node))
    best, best_fit = -1, fit_n
    path = float(np.linalg.norm(ctx.viewer[:2] - p.est[node, :2]))
    i = node - 1
    while i >= 0:
        path += float(np.linalg.norm(p.est[i + 1, :2] - p.est[i, :2]))
        if path > cfg.egocentric_lag_m:
            break
        if (region_of[i], kind(i)) != here:
            f = node_fit(p.semantics, i, label_index)
            if f is not None and f > best_fit:
                best, best_fit = i, f
        i -= 1
    if best < 0:
        return [(node, rho)]
    beta = cfg.egocentric_lag_prior
    left = beta * best_fit / (beta * best_fit + (1.0 - beta) * fit_n)
    floor = max(cfg.abstain_below, cfg.min_correspondence)
    return [(a, r) for a, r in ((node, rho * (1.0 - left)), (best, rho * left)) if r >= floor]


@dataclass
class AllocentricTerms:
    """Every intermediate of one allocentric clause in one particle (nothing attached yet): what
    :func:`ground_clause` attaches, and what ``benchmarks/language/diagnostics.py`` explains a miss with."""

    label: str | None
    skipped: str | None = None
    regions: list[int] = field(default_factory=list)  # candidate referents (the context's regions)
    landmarks: list[list[tuple[int | None, float]]] = field(default_factory=list)  # per phrase: (region, w_l)
    phi: NDArray[np.float64] | None = None  # Φ(R_f), landmarks marginalised
    prior: NDArray[np.float64] | None = None  # π_f
    labels: list[str] = field(default_factory=list)  # figure label(s)
    heard: list[NDArray[np.float64]] = field(default_factory=list)  # per label: ℓ_g, P(hear it | Λ_g)
    rho: list[NDArray[np.float64]] = field(default_factory=list)  # per label: P(Φ_f = 1)
    exclude_current: bool = True  # the robot's own region is no candidate (a robot landmark)
    #: a candidate region (room seen through a door), not a mapped region, is the likely referent: no factor
    candidates_only: bool = False
    relation_phi: NDArray[np.float64] | None = None  # Φ from the relation models alone (before salience, prior)
    combos: list[LandmarkCombo] = field(default_factory=list)  # with ``detail``: one per landmark assignment


def allocentric_terms(p: Particle, clause: Clause, *, ctx: _Context, cfg: LanguageConfig,
                      detail: bool = False) -> AllocentricTerms:
    """Landmark weights, relation scores Φ, referent prior π and correspondences P(Φ = 1) of one clause; with
    ``detail`` also each landmark assignment's scores (``combos``)."""
    sem = p.semantics
    co = cooccurrence(sem)
    robot_figure = clause.figure == ROBOT
    named = clause.landmarks if robot_figure else clause.figures
    labs = [resolve_label(sem, w) for w in named[:1] if w != ROBOT] if robot_figure else \
        [resolve_label(sem, w) for w in named]
    if not labs or any(lab is None for lab in labs):
        return AllocentricTerms(label=named[0], skipped="unknown_label")
    first = labs[0].label  # type: ignore[union-attr]
    exclude_current = True
    landmark_mapped = 1.0  # P(every landmark phrase names a region of the map)
    if robot_figure:
        lm_sets: list[list[tuple[int | None, float]]] = [[(ctx.current, 1.0)]]
    else:
        lm_sets = []
        for phrase in clause.landmarks:
            # several landmarks ("between"): pruned as pairs in _referent_scores
            keep = 0.0 if len(clause.landmarks) > 1 else None
            cands = _landmark_candidates(ctx, phrase, clause.relation, cfg, co, keep=keep)  # type: ignore[arg-type]
            if not cands:
                return AllocentricTerms(label=first, skipped="no_landmark_candidate")
            lm_sets.append(cands)
            if cfg.unmapped_landmark_mass > 0 and cands[0][0] is not None:
                landmark_mapped *= _landmark_mapped(ctx, phrase, cfg, co)
        exclude_current = all(r is None for r, _ in lm_sets[0])
    if len(ctx.regions) <= int(exclude_current):
        return AllocentricTerms(label=first, skipped="no_referent_candidate")
    halls = _halls(ctx) if clause.relation in ("across_from", "between") else []
    combos: list[LandmarkCombo] | None = [] if detail else None
    phi = _referent_scores(ctx, clause.relation, lm_sets, halls, combos_out=combos)  # type: ignore[arg-type]
    if exclude_current:
        phi = np.where(ctx.ids == ctx.current, 0.0, phi)
    relation_phi = phi
    if cfg.referent_salience is not None:  # the guide talks about places near them
        d = np.linalg.norm(ctx.figures.centroids - ctx.viewer[:2], axis=1)
        phi = phi * np.exp(-((d / cfg.referent_salience) ** 2))
    if cfg.referent_prior:
        # P(referent = R | words) ∝ p(rel | R) · P(hear the figure word | R): a corridor segment beside the
        # hall is a poor referent of "the lounge" even when it is geometrically "down the hall".
        compat = _heard(ctx, labs[0].index, co)  # type: ignore[union-attr]
        phi = phi * compat / max(float(compat.max()), 1e-12)
    if cfg.referent_mass == "normalised":
        prior = landmark_mapped * cfg.allocentric_correspondence * phi / (phi.sum() + cfg.unmapped_mass)
    else:  # each region's own G³ correspondence, as the paper's §IV-C.2 reads
        prior = cfg.allocentric_correspondence * phi
    terms = AllocentricTerms(label=first, regions=list(ctx.regions), landmarks=lm_sets, phi=phi, prior=prior,
                             exclude_current=exclude_current, relation_phi=relation_phi, combos=combos or [])
    for lab in labs:
        heard = _heard(ctx, lab.index, co)  # type: ignore[union-attr]
        exclusive = cfg.referent_mass == "normalised" and cfg.exclusive_referent
        terms.labels.append(lab.label)  # type: ignore[union-attr]
        terms.heard.append(heard)
        rho = exclusive_correspondence(prior, heard, len(sem.labels)) if exclusive else prior
        # contradicted_below (not in the paper; mapping/language/support.py): no factor where the candidate's own
        # belief speaks against the word and it is then an unlikely referent
        terms.rho.append(np.where(contradicted(prior, heard, len(sem.labels), cfg.contradicted_below), 0.0, rho))
        if cfg.posterior_support:
            # posterior_support (not in the paper; mapping/language/support.py): each candidate keeps its factor
            # only where its probability of being the referent, its own belief included, reaches abstain_below
            terms.rho[-1] = np.where(supported(prior, heard, len(sem.labels), cfg.abstain_below), terms.rho[-1], 0.0)
    mapped = len(ctx.mapped)
    if cfg.abstain_below > 0.0 and max(float(r[:mapped].max(initial=0.0)) for r in terms.rho) < cfg.abstain_below \
            and not (cfg.posterior_support and any(float(r[:mapped].max(initial=0.0)) > 0.0 for r in terms.rho)):
        # Deviation from the paper (issue 19): no mapped region is a likely referent (an ambiguous landmark, many
        # equal fits, a poor best fit), so the clause abstains rather than push every candidate a little: P(Φ=1)
        # of its best candidate (the referent's probability given the competitors' labels) is below the floor.
        # A candidate region (candidate_regions) above the floor is the referent instead: the mapped regions
        # still get nothing, the candidate's mass is reported.
        if max(float(r[mapped:].max(initial=0.0)) for r in terms.rho) >= cfg.abstain_below:
            terms.candidates_only = True
        elif cfg.abstain_keep_lead is not None and _keep_leader(terms.rho, mapped, cfg):
            # Deviation from the paper and from the abstention (abstain_keep_lead, off; docs/language.md): the
            # map does single one referent out, its P(Φ=1) only kept below the floor by ν and weak competitors;
            # that candidate alone keeps its factor, of unchanged ρ_f, the others none.
            pass
        else:
            terms.skipped = "ambiguous"
    return terms


def _keep_leader(rhos: list[NDArray[np.float64]], mapped: int, cfg: LanguageConfig) -> bool:
    """``abstain_keep_lead``: whether one mapped candidate leads every other candidate (mapped or not) by the
    factor ``abstain_keep_lead`` in each of the clause's labels; if so, every other ρ in ``rhos`` is zeroed (in
    place) and True is returned, else ``rhos`` is left alone."""
    lead = float(cfg.abstain_keep_lead)  # type: ignore[arg-type]
    best = []
    for r in rhos:
        if mapped == 0:
            return False
        i = int(np.argmax(r[:mapped]))
        second = float(np.max(np.delete(r, i), initial=0.0))
        if r[i] < max(cfg.min_correspondence, 1e-12) or r[i] < lead * second:
            return False
        best.append(i)
    for r, i in zip(rhos, best):
        keep = r[i]
        r[:] = 0.0
        r[i] = keep
    return True


def exclusive_correspondence(prior: NDArray[np.float64], heard: NDArray[np.float64], n_labels: int) -> NDArray[np.float64]:
    """P(Φ_f = 1) per candidate f such that the label factor ρ_f P(w | Λ) + (1 − ρ_f)/L on f alone gives
    f's exact marginal under "exactly one region (or none) is the referent".

    ``prior[f]`` = π_f, the relation's P(referent = f); 1 − Σπ is "none of the mapped regions" (the word
    is then uninformative, 1/L). ``heard[g]`` = ℓ_g = Σ_Λ P(Λ_g | its other evidence) P(w | Λ_g), how
    well region g's current label belief explains the word. Summing the referent out of
    Π_g P(Λ_g | ·) · [Σ_f π_f P(w | Λ_f) + π_∅ / L] leaves on region f the message
    π_f P(w | Λ_f) + K_f with K_f = Σ_{g≠f} π_g ℓ_g + π_∅ / L, i.e. the factor above with
    ρ_f = π_f / (π_f + L K_f). When every competitor is uninformative (ℓ_g = 1/L) this is π_f; a
    competitor that cannot be a "kitchen" (a hallway, ℓ_g ≪ 1/L) hands its share to the rooms that can,
    one whose belief already favours the word (labelled before) takes it from them (explaining away).
    Region f's own appearance is not used for its own factor, so nothing is counted twice."""
    total = float(prior @ heard)
    none = max(1.0 - float(prior.sum()), 0.0)
    k = total - prior * heard + none / n_labels
    return prior / np.maximum(prior + n_labels * k, 1e-300)


def ground_parse(p: Particle, parse: UtteranceParse, *, node: int, key: str, cfg: LanguageConfig,
                 record: list[Attachment] | None = None, offset: NDArray[np.float64] | None = None,
                 trace: Trace | None = None, candidates: Sequence[CandidateRegion] = (),
                 landmarks: Sequence[CandidateRegion] = ()) -> list[ClauseGrounding]:
    """Every clause of a usable parse; a rejected parse adds nothing. The label factors attached, in order,
    are appended to ``record`` when given (:func:`replay` adds them to an identical particle). ``offset``: the
    robot's motion from ``node`` to the moment the words were said, in the node's frame (odometry). ``trace``
    reports each clause before and after it is grounded. ``candidates``: the particle's candidate regions (rooms
    seen through a door, never entered; :mod:`mapping.candidate_regions`) as referents; ``landmarks``: the same as
    landmark candidates (``candidate_landmarks``)."""
    if not parse.usable or node < 0 or node >= len(p.est):
        return []
    ctx = _Context(p, node, cfg, offset, candidates, landmarks)
    # candidate_separate: the mapped regions are grounded as without candidates, and the candidates' mass is
    # measured against the mapped regions and ν apart, for their own beliefs only (docs/language.md).
    separate = cfg.candidate_separate and bool(ctx.candidates)
    mapped_ctx = _Context(p, node, cfg, offset, landmarks=landmarks) if separate else ctx

    def one(c: Clause, trace: Trace | None = None) -> ClauseGrounding:
        # The candidates' mass first: the clause's own factors would raise the mapped regions' ℓ against them.
        found = _candidate_mass(p, c, ctx, cfg) if separate and c.relation is not None else None
        g = ground_clause(p, c, node=node, key=key, cfg=cfg, ctx=mapped_ctx, record=record, trace=trace)
        if found is not None:
            g.candidates, g.candidate_labels = found
        return g

    if not trace:
        return [one(c) for c in parse.clauses]
    out = []
    for i, c in enumerate(parse.clauses):
        trace.emit(ClauseGroundingStarted(particle=p.id, key=key, node=node, clause_index=i, clause=c))
        g = one(c, trace)
        trace.emit(ClauseGrounded(particle=p.id, key=key, node=node, clause_index=i, clause=c, label=g.label,
                                  regions=tuple(g.regions.items()), skipped=g.skipped))
        out.append(g)
    return out


def _candidate_mass(p: Particle, clause: Clause, ctx: _Context, cfg: LanguageConfig,
                    ) -> tuple[list[tuple[CandidateRegion, float]], list[str]]:
    """An allocentric clause's P(Φ = 1) on each candidate region of ``ctx`` (mapped regions, candidates and ν
    competing, as in the shared grounding), at or above ``min_correspondence``, with the word of each; nothing is
    attached."""
    terms = allocentric_terms(p, clause, ctx=ctx, cfg=cfg)
    if terms.skipped is not None:
        return [], []
    mapped = len(ctx.mapped)
    found: list[tuple[CandidateRegion, float]] = []
    words: list[str] = []
    for lab, rho_all in zip(terms.labels, terms.rho):
        kept = [(c, float(r)) for c, r in zip(ctx.candidates, rho_all[mapped:]) if r >= cfg.min_correspondence]
        found += kept
        words += [lab] * len(kept)
    return found, words


def replay(p: Particle, record: Iterable[Attachment], key: str) -> None:
    """Add the label factors another particle's :func:`ground_parse` attached (same calls, same order)."""
    for a in record:
        _attach(p.semantics, a, key, None)


def _topology_token(t: Topology) -> bytes:
    """Everything of a topology that grounding reads: node → region, each region's members in order, the
    accepted edges (lengths first, so that the bytes decode one way)."""
    regions = sorted(t.members)
    sizes = np.array([(r, len(t.members[r])) for r in regions], np.int64)
    flat = np.fromiter(itertools.chain.from_iterable(t.members[r] for r in regions), np.int64)
    accepted = np.array(sorted(t.accepted), np.int64)
    head = np.array([len(t.region_of), len(regions), len(accepted)], np.int64)
    return b"".join((head.tobytes(), np.asarray(t.region_of, np.int64).tobytes(), sizes.tobytes(), flat.tobytes(),
                     accepted.tobytes()))


def identical_groups(particles: list[Particle]) -> list[list[int]]:
    """Indices of ``particles`` grouped by identical state (pose estimates, topology, semantic layer): ground_parse
    gives the same result and attaches the same factors on every particle of a group (each particle must own its
    semantic layer object). A layer without ``state_token`` puts its particle in a group of its own."""
    by_est: dict[tuple[tuple[int, ...], bytes], list[int]] = {}
    for i, p in enumerate(particles):  # the pose estimates first: cheap, and most distinct particles differ there
        by_est.setdefault((p.est.shape, np.ascontiguousarray(p.est, np.float64).tobytes()), []).append(i)
    groups: list[list[int]] = []
    for same_est in by_est.values():
        by_state: dict[tuple[bytes, bytes], list[int]] = {}
        for i in same_est:
            token = particles[i].semantics.state_token if len(same_est) > 1 else None
            if token is None:
                groups.append([i])
            else:
                by_state.setdefault((_topology_token(particles[i].topology), token()), []).append(i)
        groups.extend(by_state.values())
    return sorted(groups)


@dataclass
class HeardUtterance:
    key: str
    text: str
    node: int
    parse: UtteranceParse
    withdrawn: bool = False
    #: odometry motion from ``node`` to the utterance's time, in the node's frame (None: said at the node)
    offset: NDArray[np.float64] | None = None
    #: particle id → one ClauseGrounding per clause (the latest grounding)
    groundings: dict[int, list[ClauseGrounding]] = field(default_factory=dict)

    def regions_changed(self, particle_id: int) -> list[int]:
        return sorted({r for g in self.groundings.get(particle_id, []) for r in g.regions})


class Narration:
    """The utterances a mapper has heard, grounded into every particle (one per mapper; ``trace``: its observers)."""

    def __init__(self, config: LanguageConfig | None = None, *, trace: Trace | None = None,
                 free_space: FreeSpace | None = None) -> None:
        self.config = config or LanguageConfig()
        self.trace = trace or Trace()
        #: the tour's node scans as free space: the candidate regions (``candidate_regions``; None = none)
        self.free_space = free_space
        self.heard: dict[str, HeardUtterance] = {}
        #: utterance key → its parse, made once when the utterance arrives (before the first node too)
        self.parses: dict[str, UtteranceParse] = {}
        # The latest utterance and the groundings its re-grounding displaced (Particle.displaced holds the factors):
        # withdrawing it while nothing else was heard or re-grounded puts them back.
        self._displaced_by: str | None = None
        self._displaced_groundings: dict[str, dict[int, list[ClauseGrounding]]] = {}

    def parse(self, key: str, text: str) -> UtteranceParse:
        """``text`` parsed once under ``key``: :meth:`hear` and the map's snapshot reuse this parse."""
        if key not in self.parses:
            self.parses[key] = parse_utterance(text)
        return self.parses[key]

    def hear(self, particles: list[Particle], text: str, *, node: int, key: str | None = None,
             offset: NDArray[np.float64] | None = None) -> HeardUtterance:
        """Parse ``text`` said at ``node`` (``offset``: the odometry motion since that node), re-ground earlier
        allocentric utterances, ground this one."""
        key = key or f"utterance:{len(self.heard)}"
        if key in self.heard:
            raise ValueError(f"utterance key {key!r} already used")
        heard = HeardUtterance(key=key, text=text, node=node, parse=self.parse(key, text), offset=offset)
        if not heard.parse.usable:
            log.info("utterance %r not grounded: %s (%s)", text, heard.parse.reason, heard.parse.detail)
        self._forget_displaced(particles)
        if self.config.reground:
            live = [h for h in self.heard.values() if not h.withdrawn and h.parse.kind == "allocentric"]
            for old in live[len(live) - self.config.reground_window:] if self.config.reground_window else []:
                self._displaced_groundings[old.key] = {i: list(g) for i, g in old.groundings.items()}
                self._ground(particles, old, retract=True, keep_displaced=True)
        self._displaced_by = key
        self.heard[key] = heard
        if self.config.weigh_particles and heard.parse.kind == "egocentric":
            self._weigh(particles, heard)
        self._ground(particles, heard, retract=False)
        return heard

    def _weigh(self, particles: list[Particle], h: HeardUtterance) -> None:
        """``weigh_particles``: multiply each particle's weight by p(λ | its map before λ) for every egocentric
        label of ``h``. Particles whose current region already looks like the named place (a room split off the
        corridor before it was named) gain against those that hold it inside a corridor's region."""
        rho = self.config.egocentric_correspondence
        for p in particles:
            like = p.semantics.label_log_likelihood
            if like is None or h.node >= len(p.est):
                continue
            for fig in (f for c in h.parse.clauses for f in c.figures):
                lab = resolve_label(p.semantics, fig)
                ll = like(h.node, lab.label, rho) if lab is not None else None
                if ll is not None:
                    p.log_weight += ll
                    p.cumulative += ll

    def _ground(self, particles: list[Particle], h: HeardUtterance, *, retract: bool, keep_displaced: bool = False) -> None:
        """(Retract and) ground ``h`` in every particle: each group of identical particles (after retraction) is
        grounded once and the factors replayed on the others (``config.dedupe_grounding``). With ``keep_displaced``
        the retracted factors are kept in ``Particle.displaced``."""

        def seen(p: Particle) -> list[CandidateRegion]:
            if self.free_space is None or not self.config.candidate_regions:
                return []
            return self.free_space.candidates(p.est)

        def seen_landmarks(p: Particle) -> list[CandidateRegion]:
            if self.free_space is None or not self.config.candidate_landmarks:
                return []
            return self.free_space.candidates(p.est)

        def take_back(p: Particle) -> None:
            if keep_displaced:
                p.displaced[h.key] = p.semantics.label_factors(h.key)
            p.semantics.retract(h.key)

        # Two particles holding one layer object (a stateless layer's copies) see each other's factors: one after
        # the other then, as without dedupe.
        if not self.config.dedupe_grounding or len({id(p.semantics) for p in particles}) < len(particles):
            for p in particles:
                if retract:
                    take_back(p)
                h.groundings[p.id] = ground_parse(p, h.parse, node=h.node, key=h.key, cfg=self.config, offset=h.offset,
                                                  trace=self.trace, candidates=seen(p), landmarks=seen_landmarks(p))
            return
        if retract:  # before the state is compared: the old factors are no part of it
            for p in particles:
                take_back(p)
        groups = identical_groups(particles)
        out: dict[int, list[ClauseGrounding]] = {}
        for group in groups:
            record: list[Attachment] = []
            first = particles[group[0]]
            out[group[0]] = ground_parse(first, h.parse, node=h.node, key=h.key, cfg=self.config, record=record,
                                         offset=h.offset, trace=self.trace, candidates=seen(first),
                                         landmarks=seen_landmarks(first))
            for i in group[1:]:
                replay(particles[i], record, h.key)
                out[i] = [replace(g, regions=dict(g.regions), candidates=list(g.candidates),
                                   candidate_labels=list(g.candidate_labels)) for g in out[group[0]]]
        for i, p in enumerate(particles):  # in particle order, as without dedupe
            h.groundings[p.id] = out[i]

    def _forget_displaced(self, particles: list[Particle]) -> None:
        for p in particles:
            p.displaced.clear()
        self._displaced_by = None
        self._displaced_groundings = {}

    def withdraw(self, particles: list[Particle], key: str) -> None:
        """Retract one utterance's factors from every particle (a ``withdraw`` event, the API's ``DELETE``).

        When it is the latest utterance and nothing was re-grounded since, the earlier allocentric utterances that
        its hearing re-grounded get their previous factors back, so the marginals are exactly those before it was
        said. An older utterance is retracted alone: the re-groundings made while it was in the graph stay (they
        saw its labels as competitors), and the topology it steered stays (docs/language.md)."""
        h = self.heard[key]
        h.withdrawn = True
        for p in particles:
            p.semantics.retract(key)
        h.groundings.clear()
        if self._displaced_by == key:
            for old_key, groundings in self._displaced_groundings.items():
                for p in particles:
                    if old_key in p.displaced:
                        p.semantics.retract(old_key)
                        replay(p, p.displaced[old_key], old_key)
                self.heard[old_key].groundings = groundings
        self._forget_displaced(particles)

    def reground(self, particles: list[Particle]) -> None:
        """Ground every live allocentric utterance again on the particles' current topology and poses (and, with
        ``egocentric_visit_m``, every egocentric one: its visit's nodes may have moved to other regions since)."""
        self._forget_displaced(particles)
        kinds = ("allocentric", "egocentric") if self.config.egocentric_visit_m > 0.0 else ("allocentric",)
        for h in self.heard.values():
            if not h.withdrawn and h.parse.kind in kinds:
                self._ground(particles, h, retract=True)

