"""Per-region semantic factor graph with exact sum-product belief propagation (ICRA 2014 §IV-C, Fig. 4).

For each region r the graph is a tree rooted at the category C_r:

- C_r — Λ_r through ψ(C, Λ) = P(Λ | C) (the category–label factor, §IV-C.2);
- C_r — a_n for every node n of r through P(a_n | C_r) (the category→appearance factor, §IV-C.1);
  with ``appearance_correlation`` τ > 0 (a deviation, docs/semantic-layer.md) the nodes of one region share
  a region appearance A_r ~ P(A | C_r): each a_n equals A_r with probability τ, else it is drawn from
  P(a | C_r) on its own (τ = 0 is Fig. 4's independent a_n; the marginal P(a_n | C) is the table either way),
  or, with ``appearance_outliers="marginal"``, from the category-independent Σ_c P(c) P(a | c) (a node that
  belongs to another place: segmentation mixes corridor nodes into rooms);
- a_n — l_n (laser) and a_n — i_n (camera) through the classifiers' confusion matrices P(l | a); each
  classifier output q is a unary factor on l_n, so the message into a_n is e(a) = Σ_l P(l | a) q(l); P(l | a)
  is the model's table of the source, or the classifier's own one given with a built-in output (each shipped
  laser model of a wider field of view has its own, ``mapping.semantics.builtin.LASER_MODELS``);
- Λ_r — λ_k for every label observation, with correspondence Φ_k: P(Φ_k = 1) = ρ_k; given Φ_k = 1 the
  heard word w has P(w | Λ) = the co-occurrence table, given Φ_k = 0 it is uniform, so (summing Φ_k out)
  the message into Λ_r is m_k(Λ) = ρ_k · P(w | Λ) + (1 − ρ_k) / L;
- a *negated* label (:meth:`FactorGraphSemantics.observe_not_label`, a person's "this is not the kitchen",
  mapping.corrections; not in the paper): given Φ_k = 1 the place is not called w, P("not w" | Λ) = 1 − P(w | Λ) /
  max_Λ' P(w | Λ') (0 for w itself, partly so for its synonyms), given Φ_k = 0 it is 1 − 1/L, so m_k(Λ) = ρ_k (1 −
  P(w | Λ) / max) + (1 − ρ_k)(1 − 1/L); it is stored with ρ_k negated, so every rebuild of the messages keeps it;
- a *place* label (:meth:`FactorGraphSemantics.observe_place_label`, the egocentric "this is the kitchen")
  describes the place of the node where it was said, which is the region's place only when that node shares
  the region appearance (z_n = 1, the same switch as above; an outlier node belongs to another place that the
  segmentation mixed in): given z_n = 1 it is the factor above, given z_n = 0 uniform. Such a node sends one
  joint message log(τ e_n(A) Π_k m_k(Λ) + (1 − τ) Σ_a out(a | C) e_n(a) · L^−k) into (C_r, A_r, Λ_r) (a
  deviation, docs/semantic-layer.md); a region holding one is marginalised over its K·A·L joint states.

With ``labelled_appearance_ratio`` R (a deviation, docs/semantic-layer.md "Labelled appearance bound") a region whose
label message into C_r spans ≥ R has its appearance factor's ratios among the room categories clipped to R before the
product at C_r (:func:`labelled_appearance_bound`; regions with place labels are not bounded).

With ``appearance_region_correlation`` ρ (a deviation, docs/semantic-layer.md "Correlated node appearance") the
classifier outputs of one region's nodes are not independent looks given A_r: the region's summed node messages into
(C_r, A_r) are tempered by w_r = 1 / (1 + (N_r − 1) ρ) (N_r its nodes with a message), the power likelihood of
N_eff = N_r w_r ≤ 1/ρ independent looks (:func:`appearance_tempering`), wherever the sum enters: the region's
appearance factor, the joint of a region with place labels, the per-node appearance marginal (the other nodes' share).
With ``appearance_correlation_length`` ℓ as well (docs/semantic-layer.md "Correlation that decays with distance";
:mod:`mapping.semantics.appearance_decay`) the correlation of two nodes is ρ exp(−d / ℓ) of their distance d (the
positions given by :meth:`FactorGraphSemantics.observe_position`), and each node's message is weighted on its own by
w_n = 1 / (1 + ρ Σ_{j≠n} exp(−d_nj / ℓ)): the looks of one room count as ≤ 1/ρ, the rooms of one region add up.

With ``region_extent_cue`` (a deviation, docs/semantic-layer.md "Region extent cue";
:mod:`mapping.semantics.region_extent`) every region's C_r has one more factor, P(s_r | C_r) of the median free-space
extent of its nodes' scans, its ratios clipped to ``region_extent_max_ratio``; it enters beside the prior (the product
at C_r, the message back to a_n) in every region without a heard label (no place label, region labels spanning less
than ``HEARD_LABEL_RATIO``), and not at all in the others.

With ``unheard_category_prior`` (a deviation, docs/semantic-layer.md "Category prior of unnamed regions") the same
regions without a heard label take the semantic model's ``fitted_category_prior`` in place of its prior: one factor
log P_fit(C) − log P(C) beside the extent cue; regions with a heard label keep the model's prior.

Sum-product on this tree (with place labels: on the joint of C_r, A_r, Λ_r) is exact (with τ > 0 the pair (C_r, A_r) is one K·A-state variable, still a tree). Each region keeps the sum of its nodes' log-messages into C_r and of
its label observations' log-messages into Λ_r, so a new node or observation costs O(1) messages (one
(K, A) product and a K-vector add); the marginals of C_r and Λ_r are then two (K, L) contractions.
Splits and retractions recompute the affected regions from their members' stored messages; merges add
the two sums. Copies share the (immutable) per-node messages and copy only the dictionaries that index them.

**New label values** (issue 5): a label factor naming a room word outside the vocabulary that the curated
table ties to a category (:meth:`SemanticModel.new_label_category`) grows the layer's label set: the layer
switches to the memoised grown model (:meth:`SemanticModel.with_labels` of the model it was built with; the
same object for the same set of new words) and rebuilds every stored label message from the (word,
correspondence) it keeps with each factor, then the regions' label sums, so the marginals are those of a model
file listing the word from the start. The label set is the model's words and the new words some live factor
names: a retraction that removes the last factor naming a new word shrinks the set again (a withdrawn utterance
leaves no label value behind). So the label set is a function of the factors: layers given the same factors
(replayed ones included) hold the same labels, and queries never change it.

**No double counting** (tour-log contract): evidence is stored per (node, source, built-in?). The first
external ``appearance`` event of a source drops every built-in observation of that source already added,
and later built-in observations of that source are ignored.
"""

from __future__ import annotations

import hashlib
import itertools
import logging
from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import NDArray

from mapping.semantics.appearance_decay import decayed_look_weights
from mapping.semantics.borrowed_belief import after_merge, borrowed_belief
from mapping.semantics.hallway_bound import bounded_categories
from mapping.semantics.model import SemanticModel, Table, default_semantic_model
from mapping.semantics.region_extent import HEARD_LABEL_RATIO, RegionExtentCue, extent_log_factor

FloatArray = NDArray[np.float64]
log = logging.getLogger(__name__)
_TINY = 1e-300
_LabelFactor = tuple[str, FloatArray, str, float]  # (key, log m_k(Λ), heard word, correspondence ρ_k)


def _logsumexp_rows(log_a: FloatArray, table: FloatArray) -> FloatArray:
    """log Σ_j exp(log_a[j]) · table[j, i] for every i (``log_a`` (J,), ``table`` (J, I))."""
    m = float(log_a.max())
    return m + np.log(np.maximum(np.exp(log_a - m) @ table, _TINY))


#: Categories whose appearance ratios the labelled appearance bound leaves as fitted: a corridor's look transfers
#: across buildings (real Freiburg scans: hallways 96-98 % right, offices 3 %), the room categories' does not.
UNBOUNDED_CATEGORIES = frozenset({"hallway"})


def labelled_appearance_bound(app: FloatArray, label_msg: FloatArray, log_ratio: float,
                              bounded: NDArray[np.bool_]) -> FloatArray:
    """The region appearance factor log F(C) with its ratios among the ``bounded`` categories clipped to
    R = exp(``log_ratio``), max(log F(C), max_bounded log F − log R), when the region's label message into C
    (``label_msg``) itself spans at least log R (a label that strong: a directly heard one, ρ = 0.8 ≈ 16×); ``app``
    unchanged otherwise and for the other categories (a deviation from ICRA 2014 §IV-C, docs/semantic-layer.md
    "Labelled appearance bound")."""
    if float(label_msg.max() - label_msg.min()) < log_ratio:
        return app
    floor = float(app[bounded].max()) - log_ratio
    return np.where(bounded, np.maximum(app, floor), app)


def appearance_tempering(nodes: int, correlation: float | None) -> float:
    """w = 1 / (1 + (N − 1) ρ): the exponent on the summed appearance messages of a region of N nodes whose
    classifier outputs have pairwise correlation ρ (N_eff = N w, the design effect of an intra-class correlation;
    1 for ρ None or N ≤ 1). A deviation from ICRA 2014 Fig. 4, where every a_n — l_n factor is independent given
    A_r: a laser or camera classifier that misreads a furnished room misreads every scan of it alike, so N nodes
    reading "open area" are not N independent looks (docs/semantic-layer.md "Correlated node appearance")."""
    if correlation is None or nodes <= 1:
        return 1.0
    return 1.0 / (1.0 + (nodes - 1) * correlation)


def _normalise_log(v: FloatArray) -> FloatArray:
    p = np.exp(v - v.max())
    return p / p.sum()


class FactorGraphSemantics:
    """The semantic layer S of one particle (implements :class:`mapping.semantic_layer.SemanticLayer`)."""

    def __init__(self, model: SemanticModel | None = None, *, appearance_correlation: float = 0.0,
                 appearance_outliers: str = "category", labelled_appearance_ratio: float | None = None,
                 region_extent_cue: RegionExtentCue | None = None, region_extent_max_ratio: float = 4.0,
                 region_extent_label_ratio: float = HEARD_LABEL_RATIO,
                 appearance_region_correlation: float | None = None,
                 appearance_correlation_length: float | None = None,
                 labelled_hallway_looks: float | None = None, unheard_category_prior: bool = False) -> None:
        if appearance_region_correlation is not None and not 0.0 < appearance_region_correlation <= 1.0:
            raise ValueError(f"appearance_region_correlation must be in (0, 1], got {appearance_region_correlation}")
        if appearance_correlation_length is not None and not appearance_correlation_length > 0.0:
            raise ValueError(f"appearance_correlation_length must be > 0, got {appearance_correlation_length}")
        if appearance_correlation_length is not None and appearance_region_correlation is None:
            raise ValueError("appearance_correlation_length needs appearance_region_correlation (the correlation ρ "
                             "at distance 0)")
        if not region_extent_label_ratio >= 1.0:
            raise ValueError(f"region_extent_label_ratio must be >= 1, got {region_extent_label_ratio}")
        if not region_extent_max_ratio >= 1.0:
            raise ValueError(f"region_extent_max_ratio must be >= 1, got {region_extent_max_ratio}")
        if labelled_appearance_ratio is not None and not labelled_appearance_ratio > 1.0:
            raise ValueError(f"labelled_appearance_ratio must be > 1, got {labelled_appearance_ratio}")
        if not 0.0 <= appearance_correlation <= 1.0:
            raise ValueError(f"appearance_correlation must be in [0, 1], got {appearance_correlation}")
        if appearance_outliers not in ("category", "marginal"):
            raise ValueError(f"appearance_outliers must be 'category' or 'marginal', got {appearance_outliers!r}")
        m = model or default_semantic_model()
        self.appearance_correlation = float(appearance_correlation)
        self.appearance_outliers = appearance_outliers
        # R: in a region whose label message into C_r spans ≥ R, the appearance factor's ratios among the room
        # categories (not UNBOUNDED_CATEGORIES) are clipped to R
        # (labelled_appearance_bound; None = the paper's factor).
        self.labelled_appearance_ratio = labelled_appearance_ratio
        self._log_bound = None if labelled_appearance_ratio is None else float(np.log(labelled_appearance_ratio))
        self._bounded = np.array([c not in UNBOUNDED_CATEGORIES for c in m.category_names])
        # K: the bound clips the hallway too in a region of ≤ K effective looks (hallway_bound; None = never).
        if labelled_hallway_looks is not None and labelled_appearance_ratio is None:
            raise ValueError("labelled_hallway_looks needs labelled_appearance_ratio (the bound it extends)")
        self.labelled_hallway_looks = labelled_hallway_looks
        # ρ: a region's summed node messages into (C_r, A_r) are tempered by appearance_tempering(N_r, ρ) (None = the
        # paper's product of independent a_n — l_n factors).
        self.appearance_region_correlation = appearance_region_correlation
        # ℓ: the correlation decays as ρ exp(−d / ℓ) with the nodes' distance, each node weighted on its own
        # (appearance_decay.decayed_look_weights; None = one ρ for the whole region).
        self.appearance_correlation_length = appearance_correlation_length
        self._position: dict[int, tuple[float, float]] = {}  # node → (x, y), m (observe_position; only with ℓ)
        # region → (members, their (C, A) sum object, nodes in it, weights w_n, Σ_n w_n msg_n, node → row): ℓ
        self._looks: dict[int, tuple[tuple[int, ...], FloatArray, tuple[int, ...], FloatArray, FloatArray,
                                      dict[int, int]]] = {}
        # P(s_r | C_r) of the region extent cue (None = the paper's graph, no such factor) and log of its ratio bound.
        self.region_extent_cue = region_extent_cue
        self._log_extent_ratio = float(np.log(region_extent_max_ratio))
        self._log_heard = float(np.log(region_extent_label_ratio))
        self._extent: dict[int, float] = {}  # node → its scan's free-space extent e_n, m² (region_extent.scan_extent)
        # log P_fit(C) − log P(C): the model's fitted_category_prior in place of its prior, in every region without a
        # heard label (the extent cue's rule; None = the paper's graph, no such factor).
        if unheard_category_prior and m.fitted_category_prior is None:
            raise ValueError("unheard_category_prior needs the semantic model's fitted_category_prior")
        self.unheard_category_prior = unheard_category_prior
        self._log_unheard_prior = (np.log(np.maximum(np.array([m.fitted_category_prior[c] for c in m.category_names])
                                                     / sum(m.fitted_category_prior.values()), _TINY))
                                   - np.log(np.maximum(m.prior, _TINY))
                                   if unheard_category_prior and m.fitted_category_prior is not None else None)
        self.model = m
        self._base_model = m  # the model as given; self.model is it grown by self._grown
        self._grown: tuple[tuple[str, str], ...] = ()  # (new word, its category), sorted
        self._announced: frozenset[str] = frozenset()  # new words already warned about (by this layer's lineage)
        self.categories: tuple[str, ...] = m.category_names
        self.labels: tuple[str, ...] = m.label_names
        self._classes = tuple(m.appearance_classes)
        # Shared immutable tables.
        self._log_prior = np.log(np.maximum(m.prior, _TINY))
        self._app = m.appearance_table  # (K, A)
        self._log_app = np.log(np.maximum(self._app, _TINY))  # log P(A_r | C), (K, A)
        # Where a node that does not share A_r draws its appearance from: P(a | C) ("category", Fig. 4 at τ = 0)
        # or the category-independent marginal Σ_c P(c) P(a | c) ("marginal": a node of another place).
        if appearance_outliers == "marginal":
            self._outlier = np.broadcast_to(m.prior @ self._app, self._app.shape).copy()
        else:
            self._outlier = self._app
        self._conf = {s: m.confusion_table(s) for s in m.confusion}  # other sources: identity
        self._psi = m.label_table  # (K, L)
        self._co = m.cooccurrence  # (L, L)
        # Per-particle state (values immutable; dicts copied by copy()).
        self._region_of: dict[int, int] = {}
        self._members: dict[int, list[int]] = {}
        self._evidence: dict[int, dict[tuple[str, bool], FloatArray]] = {}  # node → (source, builtin) → log e(a)
        self._node_msg: dict[int, FloatArray] = {}  # node → log message a_n → (C_r, A_r), (K, A)
        # node → ((key, log m_k(Λ), word, ρ_k), ...): the word and correspondence rebuild m_k when labels grow
        self._node_labels: dict[int, tuple[_LabelFactor, ...]] = {}
        self._place_labels: dict[int, tuple[_LabelFactor, ...]] = {}  # the same, coupled to z_n
        self._joint_msg: dict[int, FloatArray] = {}  # node with place labels → log message into (C, A, Λ), (K, A, L)
        self._joint_sum: dict[int, FloatArray] = {}  # region → Σ of its nodes' joint log messages, (K, A, L)
        self._key_nodes: dict[str, frozenset[int]] = {}
        self._app_sum: dict[int, FloatArray] = {}  # region → Σ log messages into (C_r, A_r), (K, A)
        self._lab_sum: dict[int, FloatArray] = {}  # region → Σ log messages into Λ_r
        self._external: frozenset[str] = frozenset()
        # Digest of every appearance observation in order (chained BLAKE2b): what _evidence and _node_msg hold,
        # for state_token without hashing every node's evidence at each call.
        self._evidence_digest = bytes(32)
        self._beliefs: dict[int, tuple[FloatArray, FloatArray]] = {}
        # borrower region → lender region (borrow; regions.door_stay_peek_borrow, mapping/semantics/borrowed_belief.py)
        self._borrow: dict[int, int] = {}

    # -- topology --------------------------------------------------------------------------
    def add_node(self, node: int, region: int) -> None:
        if node in self._region_of:
            raise ValueError(f"node {node} already added")
        self._region_of[node] = region
        self._members.setdefault(region, []).append(node)
        self._app_sum.setdefault(region, self._zero_app())
        msg = self._node_msg.get(node)
        joint = self._joint_msg.get(node)
        if joint is not None:  # a place label said before it was placed
            self._joint_sum[region] = self._joint_sum[region] + joint if region in self._joint_sum else joint
        elif msg is not None:  # observed before it was placed
            self._app_sum[region] = self._app_sum[region] + msg
        for _, lm, _, _ in self._node_labels.get(node, ()):
            self._lab_sum[region] = self._lab_sum.get(region, 0.0) + lm
        self._beliefs.pop(region, None)
        if region in self._borrow:  # a borrower gaining a node reads its own evidence from now on
            self._borrow = {r: g for r, g in self._borrow.items() if r != region}

    def split(self, region: int, new_region: int, moved: list[int]) -> None:
        """Move ``moved`` into ``new_region``; both sides recomputed from their own nodes' messages."""
        gone = set(moved)
        self._members[region] = [n for n in self._members[region] if n not in gone]
        self._members[new_region] = self._members.get(new_region, []) + list(moved)
        for n in moved:
            self._region_of[n] = new_region
        self._recompute(region)
        self._recompute(new_region)

    def merge(self, keep: int, absorb: int) -> None:
        """``absorb``'s nodes join ``keep``; the two regions' factor sums combine."""
        nodes = self._members.pop(absorb, [])
        self._members.setdefault(keep, []).extend(nodes)
        for n in nodes:
            self._region_of[n] = keep
        self._app_sum[keep] = self._app_sum.get(keep, self._zero_app()) + self._app_sum.pop(absorb, self._zero_app())
        if absorb in self._lab_sum:
            self._lab_sum[keep] = self._lab_sum.get(keep, 0.0) + self._lab_sum.pop(absorb)
        if absorb in self._joint_sum:
            other = self._joint_sum.pop(absorb)
            self._joint_sum[keep] = self._joint_sum[keep] + other if keep in self._joint_sum else other
        self._beliefs.pop(keep, None)
        self._beliefs.pop(absorb, None)
        if self._borrow:
            self._borrow = after_merge(self._borrow, keep, absorb)

    def _zero_app(self) -> FloatArray:
        return np.zeros((len(self.categories), len(self._classes)))

    def _recompute(self, region: int) -> None:
        app = self._zero_app()
        for n in self._members.get(region, []):
            if n not in self._joint_msg and n in self._node_msg:
                app = app + self._node_msg[n]
        self._app_sum[region] = app
        self._recompute_labels(region)

    def _recompute_labels(self, region: int) -> None:
        """The region's label sum and joint sum from its members' stored messages (its (C, A) sum is kept)."""
        lab: FloatArray | None = None
        joint: FloatArray | None = None
        for n in self._members.get(region, []):
            if n in self._joint_msg:
                joint = self._joint_msg[n] if joint is None else joint + self._joint_msg[n]
            for _, lm, _, _ in self._node_labels.get(n, ()):
                lab = lm if lab is None else lab + lm
        if lab is None:
            self._lab_sum.pop(region, None)
        else:
            self._lab_sum[region] = lab
        if joint is None:
            self._joint_sum.pop(region, None)
        else:
            self._joint_sum[region] = joint
        self._beliefs.pop(region, None)

    # -- observations ----------------------------------------------------------------------
    def observe_appearance(self, node: int, source: str, probs: dict[str, float]) -> None:
        """An external classifier's output (tour ``appearance`` event): replaces the built-in one of ``source``."""
        if source not in self._external:
            self._external = self._external | {source}
            self._drop_builtin(source)
        self._add_evidence(node, source, probs, builtin=False)

    def observe_extent(self, node: int, extent: float) -> None:
        """The free-space extent e_n (m²) of ``node``'s scan for the region extent cue; ignored without the cue."""
        if self.region_extent_cue is None:
            return
        self._extent[node] = float(extent)
        r = self._region_of.get(node)
        if r is not None:
            self._beliefs.pop(r, None)

    def observe_position(self, node: int, x: float, y: float) -> None:
        """The position (m) of ``node`` for the decaying appearance correlation; ignored without
        ``appearance_correlation_length``."""
        if self.appearance_correlation_length is None:
            return
        self._position[node] = (float(x), float(y))
        self._chain_evidence(repr(("position", node, float(x), float(y))).encode())
        r = self._region_of.get(node)
        if r is not None:
            self._beliefs.pop(r, None)
            self._looks.pop(r, None)

    def _decayed_looks(self, region: int) -> tuple[tuple[int, ...], FloatArray, FloatArray] | None:
        """(nodes in the region's (C, A) sum, their weights w_n, Σ_n w_n msg_n) with ℓ (None: no (C, A) sum),
        cached on the region's members and its sum object (every change of either makes a new one)."""
        app = self._app_sum.get(region)
        if app is None:
            return None
        members = tuple(self._members.get(region, ()))
        cached = self._looks.get(region)
        if cached is not None and cached[1] is app and cached[0] == members:
            return cached[2], cached[3], cached[4]
        nodes = tuple(m for m in members if m in self._node_msg and m not in self._joint_msg)
        pos = np.array([self._position.get(m, (np.nan, np.nan)) for m in nodes], dtype=float).reshape(-1, 2)
        assert self.appearance_region_correlation is not None and self.appearance_correlation_length is not None
        w = decayed_look_weights(pos, self.appearance_region_correlation, self.appearance_correlation_length)
        total = np.tensordot(w, np.stack([self._node_msg[m] for m in nodes]), axes=1) if nodes else app
        self._looks[region] = (members, app, nodes, w, total, {m: i for i, m in enumerate(nodes)})
        return nodes, w, total

    def _node_weight(self, region: int, node: int) -> float:
        """The weight of ``node``'s message in ``region``'s (C, A) sum (the region's tempering without ℓ)."""
        if self.appearance_correlation_length is None:
            return self._tempering(region)
        looks = self._decayed_looks(region)
        if looks is None:
            return 1.0
        i = self._looks[region][5].get(node)  # the cache _decayed_looks just filled: node -> its row
        return 1.0 if i is None else float(looks[1][i])

    def _heard(self, region: int) -> bool:
        """``region`` holds a heard label: place labels, or region labels whose message into C_r spans ≥
        ``region_extent_label_ratio`` (the factors of unheard regions then leave it to its label and appearance)."""
        labelled = region in self._joint_sum or region in self._lab_sum
        return labelled and self.label_span(region) >= self._log_heard

    def _extent_factor(self, region: int | None) -> FloatArray | float:
        """log P(s_r | C) of ``region`` (clipped), or 0.0 without the cue and in a region with a heard label (the
        cue can never turn a heard label's category)."""
        if self.region_extent_cue is None or region is None or self._heard(region):
            return 0.0
        ext = [self._extent[n] for n in self._members.get(region, ()) if n in self._extent]
        return extent_log_factor(self.region_extent_cue, self.categories, ext, self._log_extent_ratio)

    def _unheard_prior(self, region: int | None) -> FloatArray | float:
        """log P_fit(C) − log P(C) in a region without a heard label (``unheard_category_prior``), else 0.0: a
        region the narration never named takes its category prior from the training floors' room frequencies,
        a named one keeps the model's prior (uniform: Fig. 4), so a label naming a rare category is not fought."""
        if self._log_unheard_prior is None or region is None or self._heard(region):
            return 0.0
        return self._log_unheard_prior

    def _unheard_factors(self, region: int | None) -> FloatArray | float:
        """The factors on C_r that only regions without a heard label get: the extent cue and the unheard prior."""
        return self._extent_factor(region) + self._unheard_prior(region)

    def observe_builtin(self, node: int, source: str, probs: dict[str, float], *,
                        confusion: Table | None = None) -> None:
        """A built-in classifier's output; ignored once the tour has given external events of ``source``.
        ``confusion``: that classifier's own P(l | a) (true → predicted), in place of the model's table of
        ``source`` (a wider laser model's, :data:`mapping.semantics.builtin.LASER_MODELS`)."""
        if source in self._external:
            return
        self._add_evidence(node, source, probs, builtin=True, confusion=confusion)

    def uses_builtin(self, source: str) -> bool:
        return source not in self._external

    def _vector(self, probs: dict[str, float]) -> FloatArray | None:
        q = np.array([float(probs.get(c, 0.0)) for c in self._classes])
        if not np.isfinite(q).all() or q.sum() <= 0.0:
            return None
        return q / q.sum()

    def _add_evidence(self, node: int, source: str, probs: dict[str, float], *, builtin: bool,
                      confusion: Table | None = None) -> None:
        q = self._vector(probs)
        if q is None:
            log.warning("appearance of node %d from %s names no known class: ignored", node, source)
            return
        conf = self._conf.get(source) if confusion is None else self._table_array(confusion)
        e = np.log(np.maximum(q if conf is None else conf @ q, _TINY))  # Σ_l P(l | a) q(l) for every a
        ev = dict(self._evidence.get(node, {}))
        key = (source, builtin)
        ev[key] = ev[key] + e if key in ev else e
        self._evidence[node] = ev
        self._chain_evidence(repr((node, source, builtin)).encode() + b"\0" + e.tobytes())
        self._refresh_node(node)

    def _table_array(self, table: Table) -> FloatArray:
        """(A, A) P(l | a) of a classifier's own table in the layer's appearance-class order."""
        try:
            return np.array([[table[a][b] for b in self._classes] for a in self._classes])
        except KeyError as exc:
            raise ValueError(f"confusion: no entry for appearance class {exc.args[0]!r}; classes are "
                             f"{', '.join(self._classes)}") from None

    def _chain_evidence(self, item: bytes) -> None:
        self._evidence_digest = hashlib.blake2b(self._evidence_digest + item, digest_size=32).digest()

    def _drop_builtin(self, source: str) -> None:
        self._chain_evidence(repr(("drop builtin", source)).encode())
        touched = [n for n, ev in self._evidence.items() if (source, True) in ev]
        for n in touched:
            ev = dict(self._evidence[n])
            del ev[(source, True)]
            self._evidence[n] = ev
            self._refresh_node(n, incremental=False)
        for r in {self._region_of[n] for n in touched if n in self._region_of}:
            self._recompute(r)

    def node_evidence(self, node: int) -> FloatArray:
        """log e_n(a) = Σ over the node's classifier outputs of log Σ_l P(l | a) q(l), (A,) (zeros: none)."""
        return self._node_evidence(node).copy()

    def appearance_outputs(self, region: int) -> tuple[tuple[int, str, bool], ...]:
        """The classifier outputs on ``region``'s nodes as (node, source, built-in?), by node then source: each is
        one factor (a source's outputs at one node are summed into one message, so they count as one)."""
        return tuple((n, s, b) for n in sorted(self._members.get(region, ()))
                     for s, b in sorted(self._evidence.get(n, {})))

    def without_appearance(self, node: int, source: str, builtin: bool) -> FactorGraphSemantics:
        """A copy of this layer without that classifier output at ``node``: its region recomputed from the messages
        that remain, as if the output had never been observed (provenance, docs/uncertainty.md). KeyError if absent."""
        ev = self._evidence.get(node, {})
        if (source, builtin) not in ev:
            raise KeyError(f"node {node} has no {'built-in' if builtin else 'external'} {source} output")
        new = self.copy()
        kept = {k: v for k, v in ev.items() if k != (source, builtin)}
        if kept:
            new._evidence[node] = kept
            new._refresh_node(node, incremental=False)
        else:
            new._evidence.pop(node)
            new._node_msg.pop(node, None)
            if node in new._place_labels:
                new._joint_msg[node] = new._joint_message(node)
        r = new._region_of.get(node)
        if r is not None:
            new._recompute(r)
        return new

    def _node_evidence(self, node: int) -> FloatArray:
        ev = self._evidence.get(node)
        if not ev:
            return np.zeros(len(self._classes))
        total = np.zeros(len(self._classes))
        for v in ev.values():  # one or two entries: a loop beats np.sum's list conversion
            total = total + v
        return total

    def _refresh_node(self, node: int, *, incremental: bool = True) -> None:
        """Message a_n → (C_r, A_r): log(τ e_n(A) + (1 − τ) Σ_a P(a | C) e_n(a)), (K, A); the region sum is
        updated by the difference. With τ = 0 every column is Fig. 4's log Σ_a P(a | C) e_n(a)."""
        e = self._node_evidence(node)
        top = float(e.max())
        ex = np.exp(e - top)
        mix = self._outlier @ ex  # (K,)
        tau = self.appearance_correlation
        new = top + np.log(np.maximum(tau * ex[None, :] + (1.0 - tau) * mix[:, None], _TINY))
        old = self._node_msg.get(node)
        self._node_msg[node] = new
        r = self._region_of.get(node)
        if node in self._place_labels:  # its message is the joint one (rare: one per egocentric utterance)
            self._joint_msg[node] = self._joint_message(node)
            if r is not None:
                self._recompute(r)
            return
        if incremental and r is not None:
            self._app_sum[r] = self._app_sum[r] + (new if old is None else new - old)
            self._beliefs.pop(r, None)

    def _label_message(self, label: str, correspondence: float, *, grow: bool = True) -> FloatArray | None:
        """log P(λ = ``label`` | Λ) with correspondence: log(ρ P(λ | Λ) + (1 − ρ)/L) over Λ. A word outside the
        vocabulary that the curated table ties to a category first grows the label set (``grow``, see
        :meth:`grow_label`); any other unknown word gives None, with a warning."""
        if not 0.0 <= correspondence <= 1.0:
            raise ValueError(f"correspondence must be in [0, 1], got {correspondence}")
        w = self.model.label_index(label)
        if w is None and grow:
            category = self.model.new_label_category(label)
            if category is not None:
                self.grow_label(label, category)
                w = self.model.label_index(label)
        if w is None:
            log.warning("label %r is not in the vocabulary: ignored", label)
            return None
        return self._message(w, correspondence)

    def _message(self, w: int, correspondence: float) -> FloatArray:
        """log m_k(Λ) of a label factor; a negative ``correspondence`` −ρ is the negated label's (module doc)."""
        if correspondence < 0.0:
            rho, heard = -correspondence, self._co[:, w]
            return np.log(rho * (1.0 - heard / heard.max()) + (1.0 - rho) * (1.0 - 1.0 / len(self.labels))
                          + _TINY)  # type: ignore[no-any-return]
        return np.log(correspondence * self._co[:, w] + (1.0 - correspondence) / len(self.labels))  # type: ignore[no-any-return]

    def grow_label(self, word: str, category: str) -> None:
        """Make ``word`` a new label value of ``category`` (issue 5), with a warning the first time; the value
        stays while some label factor names it (see the module doc)."""
        w = " ".join(word.lower().split())
        if w not in self._announced:
            log.warning("label %r is not in the vocabulary: a new label value of category %s", w, category)
            self._announced = self._announced | {w}
        self._set_grown(self._grown + ((w, category),))

    def _set_grown(self, grown: tuple[tuple[str, str], ...]) -> None:
        """Take the model grown by ``grown`` (:meth:`SemanticModel.with_labels`, the same object for the same
        set) and rebuild every stored label message, joint message and region label sum from the (word, ρ) of
        each factor, so every marginal is the one of a model file that listed the new words from the start."""
        model = self._base_model.with_labels(grown)
        self._grown = tuple(sorted(set(grown)))
        if model is self.model:
            return
        self.model = model
        self.labels = model.label_names
        self._psi = model.label_table
        self._co = model.cooccurrence
        for table in (self._node_labels, self._place_labels):
            for n, items in table.items():
                table[n] = tuple((k, self._message(model.label_index(w), rho), w, rho)  # type: ignore[arg-type]
                                 for k, _, w, rho in items)
        for n in self._place_labels:
            self._joint_msg[n] = self._joint_message(n)
        for r in self._members:
            self._recompute_labels(r)
        self._beliefs = {}

    def _shrink_labels(self) -> None:
        """Drop the new words no live label factor names any more (after a retraction)."""
        named = {" ".join(w.lower().split()) for table in (self._node_labels, self._place_labels)
                 for items in table.values() for _, _, w, _ in items}
        kept = tuple(item for item in self._grown if item[0] in named)
        if kept != self._grown:
            self._set_grown(kept)

    def observe_label(self, node: int, label: str, correspondence: float, *, key: str) -> None:
        """λ_k = ``label`` with P(Φ_k = 1) = ``correspondence`` on the region of ``node`` (§IV-C.2)."""
        msg = self._label_message(label, correspondence)
        if msg is None:
            return
        self._node_labels[node] = self._node_labels.get(node, ()) + ((key, msg, label, float(correspondence)),)
        self._key_nodes[key] = self._key_nodes.get(key, frozenset()) | {node}
        r = self._region_of.get(node)
        if r is not None:
            self._lab_sum[r] = self._lab_sum.get(r, 0.0) + msg
            self._beliefs.pop(r, None)

    def observe_not_label(self, node: int, label: str, correspondence: float, *, key: str) -> None:
        """"The region of ``node`` is not called ``label``" with P(Φ_k = 1) = ``correspondence`` (module doc); a
        word outside the label set is ignored with a warning (a negation grows no label value)."""
        if not 0.0 <= correspondence <= 1.0:
            raise ValueError(f"correspondence must be in [0, 1], got {correspondence}")
        w = self.model.label_index(label)
        if w is None:
            log.warning("label %r is not in the vocabulary: its negation is ignored", label)
            return
        rho = -float(correspondence)
        msg = self._message(w, rho)
        self._node_labels[node] = self._node_labels.get(node, ()) + ((key, msg, label, rho),)
        self._key_nodes[key] = self._key_nodes.get(key, frozenset()) | {node}
        r = self._region_of.get(node)
        if r is not None:
            self._lab_sum[r] = self._lab_sum.get(r, 0.0) + msg
            self._beliefs.pop(r, None)

    def observe_place_label(self, node: int, label: str, correspondence: float, *, key: str) -> None:
        """λ_k = ``label`` about the place where ``node`` is (the egocentric "this is the kitchen"), P(Φ_k = 1) =
        ``correspondence`` when that node belongs to its region's place (z_n = 1, see the module doc), else
        uninformative. With τ = 1 every node shares the region's place and this is :meth:`observe_label`."""
        msg = self._label_message(label, correspondence)
        if msg is None:
            return
        self._place_labels[node] = self._place_labels.get(node, ()) + ((key, msg, label, float(correspondence)),)
        self._key_nodes[key] = self._key_nodes.get(key, frozenset()) | {node}
        self._joint_msg[node] = self._joint_message(node)
        r = self._region_of.get(node)
        if r is not None:
            self._recompute(r)

    def _joint_message(self, node: int) -> FloatArray:
        """log(τ e_n(A) Π_k m_k(Λ) + (1 − τ) Σ_a out(a | C) e_n(a) · L^−k), (K, A, L), for a node with place labels."""
        e = self._node_evidence(node)
        top = float(e.max())
        ex = np.exp(e - top)
        mix = self._outlier @ ex  # (K,)
        msgs = [m for _, m, _, _ in self._place_labels[node]]
        lab = np.sum(msgs, axis=0)  # Σ_k log m_k(Λ), (L,)
        lm = float(lab.max())
        tau = self.appearance_correlation
        inlier = tau * ex[None, :, None] * np.exp(lab - lm)[None, None, :]
        outlier = (1.0 - tau) * mix[:, None, None] * np.exp(-len(msgs) * np.log(len(self.labels)) - lm)
        return top + lm + np.log(np.maximum(inlier + outlier, _TINY))

    def labels_at(self, node: int) -> tuple[tuple[str, FloatArray], ...]:
        """Every label factor on ``node``: (key, log m_k(Λ)), region labels then place labels."""
        return tuple((k, m) for k, m, _, _ in self._node_labels.get(node, ()) + self._place_labels.get(node, ()))

    def label_factors(self, key: str) -> tuple[tuple[bool, int, str, float], ...]:
        """The label factors held under ``key`` as (place label?, node, word, ρ), node by node: observing them again
        (``observe_place_label`` / ``observe_label``) rebuilds them."""
        out: list[tuple[bool, int, str, float]] = []
        for place, table in ((False, self._node_labels), (True, self._place_labels)):
            for n in sorted(self._key_nodes.get(key, ())):
                out += [(place, n, w, rho) for k, _, w, rho in table.get(n, ()) if k == key]
        return tuple(out)

    def retract(self, key: str) -> None:
        """Remove every label factor added under ``key``; its regions are recomputed from what remains. A new
        label value no remaining factor names is dropped (the label set shrinks back)."""
        nodes = self._key_nodes.pop(key, frozenset())
        new_words = {w for w, _ in self._grown}
        shrink = bool(new_words) and any(
            item[0] == key and " ".join(item[2].lower().split()) in new_words
            for n in nodes for item in self._node_labels.get(n, ()) + self._place_labels.get(n, ()))
        for n in nodes:
            kept = tuple(item for item in self._node_labels.get(n, ()) if item[0] != key)
            if kept:
                self._node_labels[n] = kept
            else:
                self._node_labels.pop(n, None)
            if n in self._place_labels:
                kept = tuple(item for item in self._place_labels[n] if item[0] != key)
                if kept:
                    self._place_labels[n] = kept
                    self._joint_msg[n] = self._joint_message(n)
                else:
                    self._place_labels.pop(n)
                    self._joint_msg.pop(n)
        for r in {self._region_of[n] for n in nodes if n in self._region_of}:
            self._recompute(r)
        if shrink:
            self._shrink_labels()

    # -- marginals -----------------------------------------------------------------------------
    def _belief(self, region: int) -> tuple[FloatArray, FloatArray]:
        """(P(C_r | ·), P(Λ_r | ·)): the two messages across ψ, then products at each variable."""
        lender = self._borrow.get(region) if self._borrow else None
        if lender is not None and lender in self._members:  # regions.door_stay_peek_borrow (not cached: it reads
            return borrowed_belief(self, region, lender)  # the lender's state)
        cached = self._beliefs.get(region)
        if cached is not None:
            return cached
        beta = self._lab_sum.get(region)
        if beta is None:
            beta = np.zeros(len(self.labels))
        joint = self._joint_sum.get(region)
        if joint is not None:  # place labels: C, A, Λ are marginalised jointly
            j = self._joint_log(region, joint, beta)
            j = np.exp(j - j.max())
            pc, pl = j.sum(axis=(1, 2)), j.sum(axis=(0, 1))
            out = (pc / pc.sum(), pl / pl.sum())
            self._beliefs[region] = out
            return out
        mu = _logsumexp_rows(beta, self._psi.T)  # Λ → C
        app = self._region_appearance(self._tempered_sum(region))
        if self._log_bound is not None and region in self._lab_sum:
            app = labelled_appearance_bound(app, mu, self._log_bound, self._bounded_in(region))
        alpha = self._log_prior + app + self._unheard_factors(region)  # into C from prior, nodes (extent, prior)
        nu = _logsumexp_rows(alpha, self._psi)  # C → Λ
        out = (_normalise_log(alpha + mu), _normalise_log(beta + nu))
        self._beliefs[region] = out
        return out

    def _bounded_in(self, region: int) -> NDArray[np.bool_]:
        """The categories the labelled appearance bound clips in ``region`` (:func:`bounded_categories`)."""
        if self.labelled_hallway_looks is None:
            return self._bounded
        return bounded_categories(self._bounded, self.appearance_looks(region), self.labelled_hallway_looks)

    def _tempering(self, region: int | None) -> float:
        """:func:`appearance_tempering` of ``region``: N_r = its nodes whose message is in its (C, A) sum."""
        if self.appearance_region_correlation is None or region is None:
            return 1.0
        n = sum(1 for m in self._members.get(region, ()) if m in self._node_msg and m not in self._joint_msg)
        return appearance_tempering(n, self.appearance_region_correlation)

    def _tempered_sum(self, region: int) -> FloatArray | None:
        """The region's summed node messages into (C_r, A_r), times its tempering w_r (the sum itself at w_r = 1)."""
        if self.appearance_correlation_length is not None:
            looks = self._decayed_looks(region)
            return None if looks is None else looks[2]
        app = self._app_sum.get(region)
        w = self._tempering(region)
        return app if app is None or w == 1.0 else w * app

    def _joint_log(self, region: int, joint: FloatArray, beta: FloatArray) -> FloatArray:
        """log of the region's unnormalised joint over (C, A, Λ), (K, A, L)."""
        app = self._tempered_sum(region)
        app = self._zero_app() if app is None else app
        cat_app = self._log_prior[:, None] + self._log_app + app  # (K, A)
        return cat_app[:, :, None] + np.log(np.maximum(self._psi, _TINY))[:, None, :] + beta[None, None, :] + joint

    def _region_appearance(self, app_sum: FloatArray | None) -> FloatArray:
        """log Σ_A P(A | C) exp(Σ_n log-message(C, A)) for every C: A_r summed out, (K,)."""
        if app_sum is None:
            return np.zeros(len(self.categories))
        j = self._log_app + app_sum
        m = j.max(axis=1)
        return m + np.log(np.exp(j - m[:, None]).sum(axis=1))

    def beliefs(self, region: int) -> tuple[FloatArray, FloatArray]:
        """(P(C_r | ·), P(Λ_r | ·)) of ``region``."""
        return self._belief(region)

    def borrow(self, region: int, lender: int) -> None:
        """``region`` (one node) reads its beliefs together with ``lender`` until it gains or merges nodes
        (``regions.door_stay_peek_borrow``; mapping/semantics/borrowed_belief.py)."""
        if region != lender:
            self._borrow = {**self._borrow, region: lender}

    def end_borrowing(self) -> None:
        """Every region reads its own nodes' factors only (the paper's layer)."""
        self._borrow = {}

    def category_distribution(self, region: int) -> FloatArray:
        return self._belief(region)[0].copy()

    def label_distribution(self, region: int) -> FloatArray:
        return self._belief(region)[1].copy()

    def category_factors(self, region: int) -> dict[str, FloatArray] | None:
        """The log messages into C_r whose product is ``region``'s category belief on the region path of the
        layer (``category_distribution`` = normalised exp of ``prior + appearance + extent + label``), (K,) each:
        ``prior`` (with ``unheard_category_prior``, the fitted prior in a region without a heard label); ``appearance``, the region's appearance factor as it enters (tempered by the correlation options,
        clipped by the labelled appearance bound); ``appearance_paper``, the same factor as Fig. 4 has it (every node
        message an independent look, nothing clipped); ``extent`` (zeros without the cue); ``label``, the message
        Λ_r → C_r of its label factors (zeros without). None for a region holding place labels (its C_r, A_r, Λ_r
        are marginalised jointly) or one borrowing another's belief. Read-only (diagnostics)."""
        if region in self._joint_sum or (self._borrow and region in self._borrow):
            return None
        zero = np.zeros(len(self.categories))
        beta = self._lab_sum.get(region)
        label = zero if beta is None else _logsumexp_rows(beta, self._psi.T)
        app = self._region_appearance(self._tempered_sum(region))
        if self._log_bound is not None and beta is not None:
            app = labelled_appearance_bound(app, label, self._log_bound, self._bounded_in(region))
        extent = self._extent_factor(region)
        return {"prior": self._log_prior + self._unheard_prior(region), "appearance": app,
                "appearance_paper": self._region_appearance(self._app_sum.get(region)),
                "extent": zero + extent, "label": label}

    def appearance_looks(self, region: int) -> float:
        """N_eff: the number of independent looks ``region``'s appearance factor counts its node messages as (its
        nodes with a message when no correlation option is on; Σ_n w_n with them)."""
        n = sum(1 for m in self._members.get(region, ()) if m in self._node_msg and m not in self._joint_msg)
        if self.appearance_correlation_length is not None:
            looks = self._decayed_looks(region)
            return 0.0 if looks is None else float(np.sum(looks[1]))
        return n * self._tempering(region)

    def label_span(self, region: int) -> float:
        """log(max/min) over C of the region's label factors' message into C_r, Σ_Λ ψ(C, Λ) exp(β_r(Λ)); inf when
        the region holds a place label (its joint message), 0 without label factors (``merge.label_overlap``)."""
        if region in self._joint_sum:
            return float("inf")
        beta = self._lab_sum.get(region)
        if beta is None:
            return 0.0
        mu = _logsumexp_rows(beta, self._psi.T)
        return float(mu.max() - mu.min())

    def unvisited_distributions(self, labels: Sequence[tuple[str, float]]) -> tuple[FloatArray, FloatArray]:
        """(P(C | ·), P(Λ | ·)) of a place no node stands in (a candidate region, :mod:`mapping.candidate_regions`):
        the category prior and the label factors ``labels`` (word, ρ) across ψ, no appearance. Unknown words are
        skipped (the vocabulary is not grown here)."""
        beta = np.zeros(len(self.labels))
        for word, rho in labels:
            w = self.model.label_index(word)
            if w is not None:
                beta += self._message(w, rho)
        alpha = self._log_prior
        return (_normalise_log(alpha + _logsumexp_rows(beta, self._psi.T)),
                _normalise_log(beta + _logsumexp_rows(alpha, self._psi)))

    def label_log_likelihood(self, node: int, label: str, correspondence: float) -> float | None:
        """log p(λ = ``label`` | the evidence so far) on the region of ``node``: log Σ_Λ P(Λ | ·) (ρ P(λ | Λ) +
        (1 − ρ)/L), the observation's predictive likelihood (its particle weight in a Rao-Blackwellized filter).
        A word that would grow a new label value (:meth:`grow_label`) is scored on a grown copy: this layer is
        not changed by the query. None for a word outside the vocabulary or a node in no region."""
        r = self._region_of.get(node)
        if r is not None and self.model.label_index(label) is None:
            category = self.model.new_label_category(label)
            if category is not None:
                grown = self.copy()
                grown._set_grown(grown._grown + ((" ".join(label.lower().split()), category),))  # no warning
                return grown.label_log_likelihood(node, label, correspondence)
        msg = self._label_message(label, correspondence, grow=False) if r is not None else None
        if msg is None or r is None:
            return None
        return float(np.log(self.label_distribution(r) @ np.exp(msg)))

    def appearance_distribution(self, node: int) -> FloatArray:
        """P(a_n | all evidence), over the model's appearance classes (the per-node marginal)."""
        e = self._node_evidence(node)
        r = self._region_of.get(node)
        if r is not None and (r in self._joint_sum or node in self._joint_msg):
            return self._appearance_distribution_joint(node, r, e)
        # J(C, A): everything but this node's own message, i.e. prior, label message Λ → C, P(A | C), other nodes.
        j = (self._log_prior + self._unheard_factors(r))[:, None] + self._log_app
        if r is not None:
            beta = self._lab_sum.get(r)
            if beta is not None:
                j = j + _logsumexp_rows(beta, self._psi.T)[:, None]
            own = self._node_msg.get(node)
            if self.appearance_correlation_length is None:
                j = j + self._tempering(r) * (self._app_sum.get(r, 0.0) - (0.0 if own is None else own))
            else:  # the others' weighted share: Σ_n w_n msg_n − w_own msg_own
                total = self._tempered_sum(r)
                j = j + ((0.0 if total is None else total) - (0.0 if own is None else self._node_weight(r, node) * own))
        j = np.exp(j - j.max())
        tau = self.appearance_correlation
        # Sent back to a_n: τ · [a = A_r] + (1 − τ) · outlier(a | C).
        w = tau * j.sum(axis=0) + (1.0 - tau) * (j.sum(axis=1) @ self._outlier)
        return _normalise_log(e + np.log(np.maximum(w, _TINY)))

    def _appearance_distribution_joint(self, node: int, r: int, e: FloatArray) -> FloatArray:
        """:meth:`appearance_distribution` in a region with place labels: everything but the node's own message
        on (C, A, Λ), then sent back through its switch z_n (with its own place labels on the inlier branch)."""
        beta = self._lab_sum.get(r)
        beta = np.zeros(len(self.labels)) if beta is None else beta
        joint = self._joint_sum.get(r)
        own_joint = self._joint_msg.get(node)
        if own_joint is not None:
            joint = None if joint is None else joint - own_joint
        j = self._joint_log(r, np.zeros((1, 1, 1)) if joint is None else joint, beta)
        if own_joint is None:
            own = self._node_msg.get(node)
            if own is not None:
                j = j - self._node_weight(r, node) * own[:, :, None]
            lab, k = np.zeros(len(self.labels)), 0
        else:
            lab = np.sum([m for _, m, _, _ in self._place_labels[node]], axis=0)
            k = len(self._place_labels[node])
        j = np.exp(j - j.max())
        tau = self.appearance_correlation
        inlier = (j * np.exp(lab - lab.max())[None, None, :]).sum(axis=(0, 2))  # (A,): a_n = A_r
        outlier = j.sum(axis=(1, 2)) @ self._outlier * np.exp(-k * np.log(len(self.labels)) - lab.max())
        return _normalise_log(e + np.log(np.maximum(tau * inlier + (1.0 - tau) * outlier, _TINY)))

    @property
    def appearance_classes(self) -> tuple[str, ...]:
        return self._classes

    def region_of(self, node: int) -> int | None:
        return self._region_of.get(node)

    def heard_category_mass(self, nodes: Iterable[int]) -> dict[str, float]:
        """Category → Σ ρ of the label factors (region and place labels, ρ > 0) on ``nodes``, each by the category
        whose words hold its word (``regions.label_cut_alpha``, mapping/filter/label_cut.py)."""
        cat_of = self.model.word_category
        out: dict[str, float] = {}
        for n in nodes:
            for _, _, w, rho in self._node_labels.get(n, ()) + self._place_labels.get(n, ()):
                c = cat_of.get(w)
                if c is not None and rho > 0.0:
                    out[c] = out.get(c, 0.0) + rho
        return out

    def appearance_category(self, nodes: Iterable[int]) -> str | None:
        """The most probable category of ``nodes`` from their classifier outputs alone, as one place
        (argmax_C P(C) Σ_A P(A | C) Π_n e_n(A)); None without any output."""
        e = np.zeros(len(self._classes))
        seen = False
        for n in nodes:
            if n in self._evidence:
                e += self._node_evidence(n)
                seen = True
        if not seen:
            return None
        post = self.model.prior * (self.model.appearance_table @ np.exp(e - e.max()))
        return self.categories[int(np.argmax(post))]

    # -- particles -------------------------------------------------------------------------------
    def state_token(self) -> bytes:
        """Bytes equal for two layers (of one model) only if every marginal and every future update is the same
        bit for bit: narration grounding is done once per distinct token (``Narration._ground``).

        Covered: each region's members in order (hence node → region), its three factor sums (into (C, A), Λ and
        the (C, A, Λ) joint: their bits depend on the order they were summed in, so they are compared, not
        rebuilt), every region and place label factor with its key, word and correspondence, the joint messages,
        which nodes each key touches, the external sources, τ, the outlier mode and the model object (grown models
        are memoised by their set of new words, so the object also stands for the label set). The appearance evidence (and
        the per-node messages made from it) enters as the chained digest of every observation in order, so two
        layers fed the same observations in another order count as different, and the digest (256-bit BLAKE2b)
        is the one place where equality is assumed from a hash. Not covered: the belief cache (a function of the
        sums)."""
        regions = sorted(self._members)
        parts = [self._evidence_digest, repr((self.appearance_correlation, self.appearance_outliers, id(self.model),
                                              sorted(self._external), regions)).encode(), b"\0"]
        if self._log_bound is not None:
            parts.append(repr(("labelled_appearance_ratio", self.labelled_appearance_ratio)).encode())
        if self.labelled_hallway_looks is not None:
            parts.append(repr(("labelled_hallway_looks", self.labelled_hallway_looks)).encode())
        if self.appearance_region_correlation is not None:
            parts.append(repr(("appearance_region_correlation", self.appearance_region_correlation)).encode())
        if self.appearance_correlation_length is not None:  # the positions are in the evidence digest
            parts.append(repr(("appearance_correlation_length", self.appearance_correlation_length)).encode())
        if self._log_unheard_prior is not None:
            parts.append(repr(("unheard_category_prior", self._log_heard)).encode())
        if self.region_extent_cue is not None:
            parts.append(repr(("region_extent", id(self.region_extent_cue), self._log_extent_ratio, self._log_heard,
                               sorted(self._extent.items()))).encode())
        sums = [[table.get(r) for r in regions] for table in (self._app_sum, self._lab_sum, self._joint_sum)]
        # per region: its size and which sums it has; then every member, then the sums (each of a fixed shape)
        head = [(len(self._members[r]), *(s[i] is not None for s in sums)) for i, r in enumerate(regions)]
        parts.append(np.array(head, np.int64).tobytes())
        parts.append(np.fromiter(itertools.chain.from_iterable(self._members[r] for r in regions), np.int64).tobytes())
        parts.extend(np.asarray(a, np.float64).tobytes() for a in itertools.chain.from_iterable(sums) if a is not None)
        for table in (self._node_labels, self._place_labels):
            items = sorted(table.items())
            parts.append(repr([(n, [(k, w, rho) for k, _, w, rho in msgs]) for n, msgs in items]).encode() + b"\0")
            parts.extend(m.tobytes() for _, msgs in items for _, m, _, _ in msgs)
        joints = sorted(self._joint_msg.items())
        parts.append(repr([n for n, _ in joints]).encode() + b"\0")
        parts.extend(m.tobytes() for _, m in joints)
        parts.append(repr(sorted((k, sorted(v)) for k, v in self._key_nodes.items())).encode())
        if self._borrow:  # regions.door_stay_peek_borrow
            parts.append(repr(("borrow", sorted(self._borrow.items()))).encode())
        return b"".join(parts)

    def copy(self) -> FactorGraphSemantics:
        """Independent copy: dictionaries copied, their (never mutated) arrays and tuples shared."""
        new = object.__new__(FactorGraphSemantics)
        new.__dict__.update(self.__dict__)
        new._region_of = dict(self._region_of)
        new._members = {r: list(v) for r, v in self._members.items()}
        new._evidence = dict(self._evidence)
        new._node_msg = dict(self._node_msg)
        new._node_labels = dict(self._node_labels)
        new._place_labels = dict(self._place_labels)
        new._joint_msg = dict(self._joint_msg)
        new._joint_sum = dict(self._joint_sum)
        new._key_nodes = dict(self._key_nodes)
        new._app_sum = dict(self._app_sum)
        new._lab_sum = dict(self._lab_sum)
        new._beliefs = dict(self._beliefs)
        new._extent = dict(self._extent)
        new._position = dict(self._position)
        new._looks = dict(self._looks)
        return new
