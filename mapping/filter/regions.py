"""Step 1a of Algorithm 1, region allocation: spectral bisection of the current region and the probability of
accepting it (ICRA 2014 §IV-A.1, eq. 6).

The normalised cut of Shi & Malik (2000), as used by Blanco et al. (2006) on laser-overlap
similarities: for a partition ``(A, B)`` of the nodes,

    Ncut(A, B) = cut(A, B) / assoc(A, V) + cut(A, B) / assoc(B, V),

relaxed to the generalised eigenproblem ``(D − W) y = λ D y``; the eigenvector of the second smallest
eigenvalue is split at the sweep point (between consecutive sorted entries) of minimum Ncut.

Conventions the mapper relies on: ``labels[-1]`` is always ``True`` (with nodes in creation order the
``True`` side holds the newest node, so the new region of the paper is the ``False`` side); with
``K < 2`` there is no split (``ncut = inf``, so eq. 6 gives probability 0); a similarity graph that
is already disconnected splits off the component holding the last node with ``ncut = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import eigh

from mapping.config import RegionConfig, SemmapConfig
from mapping.filter.door_stay import rejoin_entered_from
from mapping.filter.door_stay_policy import door_stay_policy
from mapping.filter.label_cut import label_cut_alpha
from mapping.trace import BisectionProposed, Trace

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.filter.shared_evidence import SharedEvidence

FloatArray = NDArray[np.float64]

#: Similarities at or below this count as "no edge" when looking for disconnected components.
_EDGE_EPS = 1e-12


@dataclass(frozen=True)
class Bisection:
    """A two-way split: ``labels`` ``(K,)`` bool (``labels[-1]`` is True) and its normalised cut."""

    labels: NDArray[np.bool_]
    ncut: float


def ncut_value(similarity: ArrayLike, labels: ArrayLike) -> float:
    """Shi & Malik's Ncut of the partition ``labels`` (inf when a side is empty or has no volume)."""
    w = np.asarray(similarity, dtype=float)
    a = np.asarray(labels, dtype=bool)
    if a.all() or not a.any():
        return math.inf
    off = w.copy()
    np.fill_diagonal(off, 0.0)
    cut = float(off[np.ix_(a, ~a)].sum())
    vol_a = float(off[a].sum())
    vol_b = float(off[~a].sum())
    if cut == 0.0:
        return 0.0
    if vol_a <= 0.0 or vol_b <= 0.0:
        return math.inf
    return cut / vol_a + cut / vol_b


def _component_of_last(adj: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Nodes connected to the last one in the symmetric adjacency ``adj`` (breadth-first, one numpy step per
    hop: the same set as ``connected_components``' label of the last node, without scipy's per-call overhead
    on the small matrices of one region)."""
    reach = np.zeros(len(adj), dtype=bool)
    reach[-1] = True
    frontier = reach.copy()
    while frontier.any():
        nxt = adj[frontier].any(axis=0) & ~reach
        reach |= nxt
        frontier = nxt
    return reach


def bisect(similarity: ArrayLike) -> Bisection:
    """Best normalised-cut split of a symmetric non-negative similarity ``(K, K)``.

    Self-similarities (the diagonal) are ignored: they add to both the degree and nothing to the cut,
    which would only bias the volumes.
    """
    w = np.array(similarity, dtype=float)
    if w.ndim != 2 or w.shape[0] != w.shape[1]:
        raise ValueError(f"similarity: must be square, got shape {w.shape}")
    if not np.isfinite(w).all() or (w < 0).any():
        raise ValueError("similarity: must be finite and non-negative")
    k = w.shape[0]
    if k < 2:
        return Bisection(labels=np.ones(k, dtype=bool), ncut=math.inf)
    w = 0.5 * (w + w.T)
    np.fill_diagonal(w, 0.0)

    # 1. Disconnected similarity graph: any union of components is a cut of value 0.
    labels = _component_of_last(w > _EDGE_EPS)
    if not labels.all():
        return Bisection(labels=labels, ncut=0.0)

    # 2. Second generalised eigenvector of (D − W) y = λ D y (D > 0 since the graph is connected).
    # Solved in the equivalent symmetric form D^-½ (D − W) D^-½ z = λ z, y = D^-½ z (cheaper than
    # the generalised solver for the same eigenpairs).
    deg = w.sum(axis=1)
    inv_sqrt = 1.0 / np.sqrt(deg)
    norm_lap = np.eye(k) - inv_sqrt[:, None] * w * inv_sqrt[None, :]
    _, vec = eigh(norm_lap, subset_by_index=[1, 1], driver="evr")
    y = inv_sqrt * vec[:, 0]

    # 3. Sweep: the prefix sets of the sorted eigenvector; Ncut of each in O(K²) via cumulative sums.
    order = np.argsort(y, kind="stable")
    ws = w[np.ix_(order, order)]
    d_sorted = deg[order]
    vol_prefix = np.cumsum(d_sorted)[:-1]
    inner = np.cumsum(np.cumsum(ws, axis=0), axis=1).diagonal()[:-1]  # W(S, S) for each prefix S
    cut = vol_prefix - inner
    vol_total = float(deg.sum())
    vol_rest = vol_total - vol_prefix
    with np.errstate(divide="ignore", invalid="ignore"):
        nc = np.where((vol_prefix > 0) & (vol_rest > 0), cut / vol_prefix + cut / vol_rest, np.inf)
    # Only split between distinct eigenvector values: equal entries cannot be told apart.
    ys = y[order]
    nc = np.where(np.diff(ys) > 1e-12 * max(1.0, float(np.abs(ys).max())), nc, np.inf)
    if not np.isfinite(nc).any():
        # Degenerate spectrum (e.g. all similarities equal): fall back to the median split.
        best = k // 2 - 1
    else:
        best = int(np.argmin(nc))
    labels = np.zeros(k, dtype=bool)
    labels[order[: best + 1]] = True
    if not labels[-1]:
        labels = ~labels
    return Bisection(labels=labels, ncut=ncut_value(w, labels))


def bisection_probability(ncut: float, *, alpha: float) -> float:
    """Eq. 6: ``P(s | Ncut) = 1 / (1 + α·Nc³)``; 0 for an impossible split (``ncut = inf``)."""
    if alpha < 0:
        raise ValueError("alpha: must be non-negative")
    if ncut < 0 or math.isnan(ncut):
        raise ValueError(f"ncut: must be a non-negative number, got {ncut}")
    if math.isinf(ncut):
        return 0.0
    return 1.0 / (1.0 + alpha * ncut**3)


def cut_alpha(members: tuple[int, ...], moved: list[int], *, config: SemmapConfig, evidence: SharedEvidence) -> float:
    """The α of eq. 6 for the cut of ``members`` that moves ``moved``: ``door_alpha`` when the cut follows the
    doorways the robot drove through (:meth:`Passages.cut_kind` "door"), ``open_alpha`` when the path crosses
    between the sides through a wider passage ("open"), else (or when the option is unset) ``alpha``.

    Deviation from the paper (one α for every cut; docs/semantic-graph.md): the normalised cut divides by each
    side's volume, so a small, tight room entered briefly keeps a high Nc and eq. 6 rejects its cut, while a long
    corridor (a chain of nodes that do not all see each other) has low-Nc cuts anywhere along it. The doorway the
    robot drove through is what tells a room's boundary from a place in the middle of a corridor.

    With ``uniform_alpha`` set, a cut whose every crossing is as wide as the path either side of it
    (:meth:`Passages.uniformity` within ``ln(uniform_ratio)``) takes ``uniform_alpha`` first. Deviation from the
    paper (beyond the door / open distinction): eq. 6 accepts low-Nc cuts inside a long hall (the varied test bed's
    office_g hall, 3.2 m wide, cut into 14-16 regions), whose crossings are wider than a door like an open-plan
    room's 1.5-5 m gaps; what differs is that the hall goes on as wide as it is through the cut, while an
    opening into another room is narrower or wider than the space on one side."""
    cfg = config.regions
    passages = evidence.similarity.passages
    if cfg.uniform_alpha is not None:
        change = passages.uniformity(members, moved, door_width=config.doorways.width, reach=cfg.uniform_reach)
        if change is not None and change <= math.log(cfg.uniform_ratio):
            return cfg.uniform_alpha
    if cfg.door_alpha is None and cfg.open_alpha is None:
        return cfg.alpha
    kind = passages.cut_kind(members, moved, door_width=config.doorways.width)
    if kind == "door" and cfg.door_alpha is not None:
        return cfg.door_alpha
    if kind == "open" and cfg.open_alpha is not None:
        return cfg.open_alpha
    return cfg.alpha


def excursion_ratio(similarity: ArrayLike, inside: ArrayLike) -> float:
    """Size-normalised cut of a small side ``inside`` (bool ``(K,)``, at least two nodes): the mean similarity of
    its nodes to the other nodes that see any of them, over the mean similarity among its own nodes; 0 when no
    other node sees them, inf when its own nodes do not see each other.

    Unlike the normalised cut, which divides the cut by the side's volume (so a side of two or three nodes that a
    long corridor sees through a door keeps Nc 0.4-1), both means are per node pair: a room whose nodes see each
    other and see the corridor only through the door scores low whatever the sizes of the two sides."""
    w = np.asarray(similarity, dtype=float)
    a = np.asarray(inside, dtype=bool)
    if a.sum() < 2:
        raise ValueError("inside: needs at least two nodes")
    own = w[np.ix_(a, a)][~np.eye(int(a.sum()), dtype=bool)]
    inner = float(own.mean())
    across = w[np.ix_(a, ~a)]
    seen = across.max(axis=0) > _EDGE_EPS
    if not seen.any():
        return 0.0
    if inner <= _EDGE_EPS:
        return math.inf
    return float(across[:, seen].mean()) / inner


def side_ratio(p: Particle, side: list[int], nodes: tuple[int, ...], *, evidence: SharedEvidence) -> float:
    """:func:`excursion_ratio` of the nodes ``side`` (at least two) within the region ``nodes``, on the similarity
    the bisection reads (pairs with a node of ``side`` only)."""
    inside = set(side)
    order = [*side, *(n for n in nodes if n not in inside)]
    w = np.zeros((len(order), len(order)))
    for a in range(len(side)):
        for b in range(len(order)):
            if a != b:
                w[a, b] = w[b, a] = evidence.similarity.overlap(order[a], order[b], p.est)
    return excursion_ratio(w, np.arange(len(order)) < len(side))


def _apply_cut(
    p: Particle, region: int, nodes: tuple[int, ...], moved: list[int], *, ncut: float, probability: float,
    outcome: Literal["accepted", "rejected", "small_side"], trace: Trace,
) -> int | None:
    """The end of every cut's draw: an accepted cut splits ``moved`` off ``region`` as R_i (topology and semantic
    layer), and the draw is reported as a ``BisectionProposed`` (``ncut`` = the cut's value or ratio). Returns R_i,
    or None when the cut was not accepted."""
    created = None
    if outcome == "accepted":
        created = p.topology.split(region, moved)
        p.semantics.split(region, created, moved)
    if trace:
        trace.emit(BisectionProposed(
            particle=p.id, region=region, members=nodes, moved=tuple(moved), ncut=float(ncut),
            probability=float(probability), outcome=outcome, created=created,
        ))  # fmt: skip
    return created


def door_stay_cut(
    p: Particle, region: int, *, config: SemmapConfig, evidence: SharedEvidence, rng: np.random.Generator, trace: Trace
) -> int | None:
    """The cut at a doorway the robot has just gone through (``regions.door_stay_alpha``; beyond the paper). When
    the newest node lies just past a doorway (:meth:`Passages.past_door`), the current region's older nodes (at
    least ``regions.min_nodes``) are split off as R_i with probability ``1 / (1 + door_stay_alpha · r³)``, eq. 6's
    form on ``r``, the mean similarity of the newest node to the region's ``door_stay_reach`` newest older nodes
    farther than ``regions.excursion_door_distance`` from the door (the path before it, past the door's
    surroundings, from where one sees through a doorway: 0 when none of them sees it, as a place behind a doorway
    is not co-visible, and when there are none unless ``regions.door_stay_unseen`` says otherwise
    (:func:`mapping.filter.unseen_door.door_stay_ratio`), 1 when all do, as across a gap between furniture inside one
    room). The newest node alone stays in the current region (a side of one
    node, which eq. 6 never proposes: ``min_nodes``). One draw per node past a doorway; its ``BisectionProposed``
    carries ``r`` as its ``ncut``. Returns the new region, or None.

    Deviation from the paper (eq. 6 draws only the spectral cut, on its Ncut; docs/semantic-graph.md "Door-stay
    cut"): a room the robot enters for two to five nodes is a side of a few nodes whose normalised cut stays high
    (Ncut divides by the side's volume), so eq. 6 rarely accepts it, and while the robot is in the room it is in a
    region that is mostly the place it came from: a place label heard there ("I'm at the study") lands on that
    place. The doorway the robot drove through marks where the cut goes, and the cut can be drawn as soon as the
    robot is past it; the draw on the way out (the first node past the room's door) gives the room its region.
    With ``regions.door_stay_rejoin`` set, an accepted cut is followed by
    :func:`mapping.filter.door_stay.rejoin_entered_from`: coming out into the place the split-off nodes were
    entered from, the newest node joins that place's region. With ``regions.door_stay_exit_room`` set, the cut drawn
    where the newest node ends a short excursion that the draw on the way in left in the region moves the excursion's
    nodes only (:func:`mapping.filter.room_exit.room_left_uncut`; docs/semantic-graph.md "Door-stay cut on the way
    out of a room")."""
    cfg = config.regions
    assert cfg.door_stay_alpha is not None
    nodes = tuple(p.topology.members[region])
    newest = max(nodes)
    if not evidence.similarity.passages.past_door(newest, door_width=config.doorways.width):
        return None
    # The options' vetoes and re-selections, in the order door_stay_policy.py documents.
    cut = door_stay_policy(cfg).cut(p, region, nodes, newest, config=config, evidence=evidence, trace=trace)
    if cut is None:
        return None  # no door-stay cut and no draw
    draw = rng.random()
    if cut.ratio is None:
        # Vetoed at the draw: the draw is made all the same, so the random stream of the later draws (shared by the
        # particles) is the one without the option.
        return None
    moved, ratio = cut.moved, cut.ratio
    prob = bisection_probability(ratio, alpha=cfg.door_stay_alpha)
    outcome: Literal["accepted", "rejected"] = "accepted" if draw < prob else "rejected"
    created = _apply_cut(p, region, nodes, moved, ncut=ratio, probability=prob, outcome=outcome, trace=trace)
    if created is not None and cfg.door_stay_rejoin is not None:
        # Out of a room into the place it was entered from: the newest node rejoins that place (door_stay.py).
        rejoin_entered_from(p, region, created, config=config, evidence=evidence, trace=trace)
    return created


def excursion_cut(
    p: Particle, region: int, *, config: SemmapConfig, evidence: SharedEvidence, rng: np.random.Generator, trace: Trace
) -> int | None:
    """The cut of a short excursion (``regions.excursion_alpha``; beyond the paper). When the newest node ends an
    excursion of the current region (:meth:`Passages.excursions`: the robot went through a doorway and has just
    come back out by the same one) and it came back out into the place it went in from (the nodes either side of
    the excursion see each other), the excursion is split off as R_i with probability
    ``1 / (1 + excursion_alpha · r³)``, eq. 6's form on the size-normalised cut ``r`` (:func:`excursion_ratio`).
    One draw per excursion, when the robot comes out; its ``BisectionProposed`` carries ``r`` as its ``ncut``.
    Returns the new region, or None."""
    cfg = config.regions
    assert cfg.excursion_alpha is not None
    nodes = tuple(p.topology.members[region])
    newest = max(nodes)
    if evidence.similarity.passages.passage(newest - 1) >= config.doorways.width:
        return None  # the last stretch is no doorway: no excursion ends here (the common case, checked first)
    runs = evidence.similarity.passages.excursions(
        nodes, p.est[:, :2], door_width=config.doorways.width, door_distance=cfg.excursion_door_distance,
        min_nodes=max(cfg.min_nodes, 2), max_nodes=cfg.excursion_max_nodes,
    )  # fmt: skip
    if not runs or runs[-1][-1] + 1 != newest:
        return None
    moved = runs[-1]
    if evidence.similarity.overlap(moved[0] - 1, newest, p.est) <= _EDGE_EPS:
        return None  # out into another place (a room left for the next room through adjacent doors)
    ratio = side_ratio(p, moved, nodes, evidence=evidence)
    prob = bisection_probability(ratio, alpha=cfg.excursion_alpha)
    outcome: Literal["accepted", "rejected"] = "accepted" if rng.random() < prob else "rejected"
    return _apply_cut(p, region, nodes, moved, ncut=ratio, probability=prob, outcome=outcome, trace=trace)


def bisect_region(
    p: Particle, region: int, *, config: SemmapConfig, evidence: SharedEvidence, rng: np.random.Generator, trace: Trace
) -> int | None:
    """Split ``region`` with probability 1/(1+α Nc³); the part without the new node becomes R_i (returned, or
    None when the region stays whole). With ``regions.excursion_alpha`` set, a short excursion through one doorway
    is tried first (:func:`excursion_cut`); with ``regions.door_stay_alpha`` set, then the cut at a doorway the robot
    has just gone through (:func:`door_stay_cut`)."""
    if config.regions.excursion_alpha is not None:
        created = excursion_cut(p, region, config=config, evidence=evidence, rng=rng, trace=trace)
        if created is not None:
            return created
    if config.regions.door_stay_alpha is not None:
        created = door_stay_cut(p, region, config=config, evidence=evidence, rng=rng, trace=trace)
        if created is not None:
            return created
    members = p.topology.members[region]
    min_side = config.regions.min_nodes
    if len(members) < 2 * min_side:
        return None
    nodes = tuple(members)  # before the split changes ``members``
    cut = evidence.similarity.bisection(nodes, p.est)
    moved = [n for n, side in zip(nodes, cut.labels) if not side]
    alpha = cut_alpha(nodes, moved, config=config, evidence=evidence)
    if config.regions.label_cut_alpha is not None:  # beyond the paper: sides heard as different places (label_cut.py)
        alpha = label_cut_alpha(p, nodes, moved, alpha, config.regions)
    prob = bisection_probability(cut.ncut, alpha=alpha)
    outcome: Literal["accepted", "rejected", "small_side"]
    if len(moved) < min_side or len(nodes) - len(moved) < min_side:
        outcome = "small_side"
    else:
        outcome = "rejected" if rng.random() >= prob else "accepted"
    return _apply_cut(p, region, nodes, moved, ncut=cut.ncut, probability=prob, outcome=outcome, trace=trace)


def fixed_region(p: Particle, k: int, config: RegionConfig) -> int | None:
    """The old framework's allocation (``baseline = "fixed"``): a new sequential region every
    ``baseline_nodes`` nodes; None for the current region."""
    if k == 0:
        return None
    current = p.topology.members[p.topology.current_region]
    if config.baseline == "fixed" and len(current) >= config.baseline_nodes:
        return p.topology.new_region()
    return None

