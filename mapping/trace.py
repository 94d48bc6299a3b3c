"""What the mapper reports at each step of Algorithm 1, for whoever watches it (diagnostics, tests, tools).

A :class:`SemanticGraphMapper` built with ``observers=[...]`` calls each observer with one small frozen event per
step, in the order the steps run: the step's inputs and outputs as plain values, never the mapper's objects. An
observer that wants more of the state reads the mapper's public attributes (``mapper.particles[event.particle]``)
while it is called: events are delivered synchronously, before the mapper goes on. Without observers nothing is
built, so watching costs nothing when nobody watches, and the map is the same either way (tests/test_trace.py).

Events of one particle carry its index in ``mapper.particles`` (equal to its ``id``); :class:`Resampled` says which
old index each new slot descends from, so a lineage's history can follow its particle through resampling.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, Protocol, TypeAlias

if TYPE_CHECKING:
    from mapping.language.parser import Clause


@dataclass(frozen=True, slots=True)
class NodeAdded:
    """A new trajectory node ``node`` (scan time ``t``), before the particles take their step for it."""

    node: int
    t: float


@dataclass(frozen=True, slots=True)
class BisectionProposed:
    """Step 2 (eq. 6, §IV-A.1): the spectral cut of ``region`` (nodes ``members``) proposed in one particle.

    ``moved`` are the nodes of the side without the newest node (R_i if created); ``probability`` is
    1/(1 + α Nc³). ``outcome`` is ``small_side`` when a side has fewer than ``regions.min_nodes`` (no draw),
    else the eq. 6 draw's ``accepted`` / ``rejected``; ``created`` is the new region's id when accepted."""

    particle: int
    region: int
    members: tuple[int, ...]
    moved: tuple[int, ...]
    ncut: float
    probability: float
    outcome: Literal["accepted", "rejected", "small_side"]
    created: int | None


@dataclass(frozen=True, slots=True)
class EdgesProposed:
    """Step 3 (eq. 7-11, §IV-A.2): one proposal round from ``region`` in one particle, before any match.

    ``candidates`` are the regions within ``edge_radius`` with their p_x · p_s (eq. 8-11, after the semantic
    floor), most probable first; ``drawn`` those the eq. 7a draws kept, ``sampled`` the first
    ``max_edge_proposals`` of them (the ones scan-matched). ``excluded`` is the current region when it may not
    be a candidate, else -1; ``merge`` whether the round ends with the merge test; ``at_finish`` whether it is
    one of the end-of-tour rounds (:meth:`SemanticGraphMapper.finish`)."""

    particle: int
    region: int
    excluded: int
    candidates: tuple[tuple[int, float], ...]
    drawn: tuple[int, ...]
    sampled: tuple[int, ...]
    merge: bool
    at_finish: bool


#: Where a proposed region edge came from: the spatial prior within ``edge_radius`` (eq. 8-9), the covariance-grown
#: radius beyond it (``search_grow_xy_max``), place recognition (``place_recognition``; with ``+spatial``/``+grown``
#: when the spatial prior proposed it too, the match then starting from the appearance alignment), or a region
#: already adjacent (the merge test's match).
ProposalSource: TypeAlias = Literal["spatial", "grown", "place", "place+spatial", "place+grown", "adjacent"]


@dataclass(frozen=True, slots=True)
class MatchChecked:
    """The scan-match verification of ``region`` against ``other`` (§IV-A.2-3): ``proposal = "edge"`` for a sampled
    edge, ``"adjacent"`` for a connected region that passed the similarity gate (``merge_adjacent_overlap``).

    The match places node ``cur_node`` (of ``region``'s cloud) at ``pose`` (x, y, θ) in the frame of ``ref_node``
    (of ``other``'s): a converged edge match is this constraint of the pose graph, unless a verification refuses
    it. ``rmse`` is the match's inlier RMSE, ``source`` where the proposal came from and ``descriptor_distance``
    the Scan Context distance of an appearance proposal (else None)."""

    particle: int
    region: int
    other: int
    proposal: Literal["edge", "adjacent"]
    converged: bool
    reason: str
    fitness: float
    ref_node: int
    cur_node: int
    pose: tuple[float, float, float]
    rmse: float
    source: ProposalSource
    descriptor_distance: float | None


@dataclass(frozen=True, slots=True)
class EdgesAccepted:
    """The round's verified edges that became region edges (``accepted``), and those the closure consistency test
    (``closure_chi2``) removed again (``inconsistent``); emitted for every round, both possibly empty."""

    particle: int
    region: int
    accepted: tuple[int, ...]
    inconsistent: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class RegionsMerged:
    """Step 4 (§IV-A.3): region ``absorb`` joined region ``keep``; ``test`` is the merge test that region passed
    (``accepted_edge``: merge_overlap on a region joined by an edge of this round; ``adjacent``:
    merge_adjacent_overlap on a region already connected; ``uniform_hall``: ``merge.uniform_hall``, one hall's two
    visits; ``covisible_space``: ``merge.covisible_space``, two pieces of one walled space; ``door_stay_rejoin``:
    ``regions.door_stay_rejoin``, the node past a room's door back in the region the room was entered from)."""

    particle: int
    keep: int
    absorb: int
    test: Literal["accepted_edge", "adjacent", "uniform_hall", "covisible_space", "door_stay_rejoin"]


@dataclass(frozen=True, slots=True)
class ProposalRoundDone:
    """The proposal round of :class:`EdgesProposed` ended (after its merges, if any)."""

    particle: int
    region: int


@dataclass(frozen=True, slots=True)
class ParticleWeighted:
    """Step 6 (§IV-D): the laser log-likelihood of node ``node``'s scan added to the particle's weight."""

    particle: int
    node: int
    log_likelihood: float


@dataclass(frozen=True, slots=True)
class Resampled:
    """Systematic resampling (effective sample size ``ess`` below the threshold): new slot i descends from the
    particle at old index ``parents[i]`` (the first pick keeps the object, later picks are copies)."""

    parents: tuple[int, ...]
    ess: float


@dataclass(frozen=True, slots=True)
class RejectedClosure:
    """One pose-graph closure the robust solve rejected: pose of node ``b`` in ``a``'s frame (``measurement``, x y
    θ) with its ``information`` (row-major 3×3), its χ² at iSAM2's estimate before the solve, its GNC weight, and
    whether it was added in an earlier round (``old``) rather than this one."""

    a: int
    b: int
    measurement: tuple[float, ...]
    information: tuple[float, ...]
    chi2: float
    weight: float
    old: bool


@dataclass(frozen=True, slots=True)
class ClosuresRevised:
    """The robust back end (``topology.robust_backend``) solved one particle's whole pose graph after a round
    that added closures (some closure exceeded ``robust_chi2``): the ``rejected`` closures leave its pose graph
    right after this event (an observer reading ``mapper.particles[particle].poses`` sees them still in it), the
    ``kept`` others stay."""

    particle: int
    rejected: tuple[RejectedClosure, ...]
    kept: int


@dataclass(frozen=True, slots=True)
class ClauseGroundingStarted:
    """§IV-C.2: clause ``clause_index`` of utterance ``key`` is about to be grounded in one particle (nothing
    attached yet). With ``LanguageConfig.dedupe_grounding`` only the first particle of each group of identical
    particles is grounded (the others get its factors replayed), so only it is reported."""

    particle: int
    key: str
    node: int
    clause_index: int
    clause: Clause


@dataclass(frozen=True, slots=True)
class LandmarkCombo:
    """One landmark assignment of an allocentric clause: its weight Π w_l, the relation model's raw score of each
    candidate region (before the fitted sharpness and floor) and which candidates it never relates (the landmark
    itself, its corridor)."""

    weight: float
    scores: tuple[float, ...]
    never: tuple[bool, ...]


@dataclass(frozen=True, slots=True)
class ReferentsScored:
    """§IV-C.2: one allocentric clause's relation scores in one particle, reported while it is grounded (after
    :class:`ClauseGroundingStarted`): the candidate ``regions`` (the robot's ``current`` one excluded when
    ``exclude_current``), the robot's pose ``viewer`` and the regions' node centroids, every landmark assignment
    (:class:`LandmarkCombo`), and Φ per region (landmarks marginalised, current excluded; before the optional
    salience and referent prior)."""

    particle: int
    key: str
    node: int
    relation: str
    regions: tuple[int, ...]
    current: int
    exclude_current: bool
    viewer: tuple[float, ...]
    centroids: tuple[tuple[float, ...], ...]
    combos: tuple[LandmarkCombo, ...]
    phi: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class ClauseGrounded:
    """The clause of :class:`ClauseGroundingStarted` grounded: the referent regions and their P(Φ = 1), in the
    order they were attached, or why nothing was (``skipped``)."""

    particle: int
    key: str
    node: int
    clause_index: int
    clause: Clause
    label: str | None
    regions: tuple[tuple[int, float], ...]
    skipped: str | None


@dataclass(frozen=True, slots=True)
class ClosureRefused:
    """A converged edge match (:class:`MatchChecked`) that a check before the pose graph refused: ``test`` names
    it, ``value`` is the closure's score on it and ``bound`` the largest it may have (``heading``: the match's
    heading disagreement with the registered odometry chain between its two nodes and the bound at that chain's
    path length, degrees; ``closures.heading_sigma0_deg``; ``place_heading``: an appearance match's heading
    disagreement with the particle's estimate and the bound at the path and turn since the particle's last closure,
    degrees; ``place_recognition.heading_sigma0_deg``; ``finish_graph``: a finish-round match's χ² against the
    particle's pose graph before the round, ``closures.finish_graph_chi2``; ``spatial_ambiguity``: a long
    spatial-prior match's second correlative peak over its first and the ratio it must stay below,
    ``closures.spatial_ambiguity_nodes``). The region edge ``region``-``other`` is also among the
    round's :class:`EdgesAccepted` ``inconsistent``."""

    particle: int
    region: int
    other: int
    ref_node: int
    cur_node: int
    pose: tuple[float, float, float]
    test: Literal["heading", "place_heading", "finish_graph", "spatial_ambiguity"]
    value: float
    bound: float


@dataclass(frozen=True, slots=True)
class MapRescored:
    """``weights.finish_rescore``: the particle's whole-map laser log-likelihood (every node's scan at its
    estimates) before and after the finish round; ``after - before`` was added to its weight."""

    particle: int
    before: float
    after: float


@dataclass(frozen=True, slots=True)
class RevisitWeighted:
    """``weights.revisit_closures``: the tempered likelihood of closure (``ref_node``, ``cur_node``)'s later scan
    against the revisited place's scans at the particle's estimates, added to its weight
    (:mod:`mapping.filter.revisit_weight`)."""

    particle: int
    ref_node: int
    cur_node: int
    log_likelihood: float


@dataclass(frozen=True, slots=True)
class ClosureShared:
    """``closures.share_agreeing_chi2``: particle ``particle`` took the long closure (``ref_node``, ``cur_node``) that
    slot ``holder`` accepted in the step, its estimate agreeing with it at ``chi2``
    (:mod:`mapping.filter.closure_sharing`); ``closures.share_proposals_chi2``: the particle's own round on that
    proposal accepted a closure (:mod:`mapping.filter.shared_proposals`)."""

    particle: int
    holder: int
    ref_node: int
    cur_node: int
    chi2: float


MapperEvent: TypeAlias = (
    NodeAdded | BisectionProposed | EdgesProposed | MatchChecked | EdgesAccepted | RegionsMerged | ProposalRoundDone
    | ParticleWeighted | Resampled | ClosuresRevised | ClauseGroundingStarted | ReferentsScored | ClauseGrounded
    | ClosureRefused | MapRescored | RevisitWeighted | ClosureShared
)


class MapperObserver(Protocol):
    """Anything called with each :data:`MapperEvent` (a function, or an object with ``__call__``)."""

    def __call__(self, event: MapperEvent) -> None: ...


class Trace:
    """The observers of one mapper. Falsy without observers: callers test it before building an event."""

    __slots__ = ("_observers",)

    def __init__(self, observers: Iterable[MapperObserver] = ()) -> None:
        self._observers = tuple(observers)

    def __bool__(self) -> bool:
        return bool(self._observers)

    def emit(self, event: MapperEvent) -> None:
        for observer in self._observers:
            observer(event)


class EventLog:
    """An observer that keeps every event, in order (tests, small tools)."""

    def __init__(self) -> None:
        self.events: list[MapperEvent] = []

    def __call__(self, event: MapperEvent) -> None:
        self.events.append(event)
