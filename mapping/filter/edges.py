"""Step 1b of Algorithm 1, its first part: region-edge proposals from the spatial-semantic prior of ICRA 2014
§IV-A.2 (eq. 7-11). The scan match that verifies a proposed edge is :mod:`mapping.filter.closures`.

When a region R_i is created, an edge to every other region R_j (not the current one) is
sampled independently (eq. 7a) with probability p_x · p_s (eq. 7b):

* p_x (eq. 8-9): the expectation of 1/(1 + γ d²) over the distance d between the two regions'
  mean nodes, with d approximated by a folded Gaussian (the paper's choice). Its mean is the
  distance of the estimated mean-node positions; its variance is that of the difference
  projected on the line between them. We take the difference's covariance as Σ_i + Σ_j from
  the two nodes' marginals (ignoring their cross-covariance): a documented over-estimate that
  avoids a joint-marginal query per candidate.
* p_s (eq. 10-11): with a uniform saliency prior θ, Σ_{Λ} p(Λ_i = Λ) p(Λ_j = Λ) normalised as
  the cosine similarity of the two label distributions (uniform distributions give 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mapping.config import EdgeProposalConfig, SearchWindowConfig, SemmapConfig
from mapping.filter.place_recognition import PlaceIndex, PlaceRecognizer
from mapping.geometry import compose, inverse
from mapping.trace import EdgesProposed, ProposalSource, Trace

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.filter.shared_evidence import SharedEvidence

FloatArray = NDArray[np.float64]

# Gauss-Hermite nodes for E[f(X)], X ~ N(mu, s²): E = Σ w_k f(mu + √2 s x_k) / √π.
_GH_X, _GH_W = np.polynomial.hermite.hermgauss(16)


def spatial_prior(mean_i: ArrayLike, mean_j: ArrayLike, cov_ij: ArrayLike, *, gamma: float) -> float:
    """p_x of eq. 8-9: E[1/(1+γ d²)] with d = |N(μ_d, σ_d²)| (folded Gaussian).

    ``mean_i``/``mean_j`` are the mean nodes' (x, y); ``cov_ij`` the (2, 2) covariance of their difference.
    """
    delta = np.asarray(mean_i, dtype=float)[:2] - np.asarray(mean_j, dtype=float)[:2]
    mu = float(np.hypot(*delta))
    cov = np.asarray(cov_ij, dtype=float)[:2, :2]
    if mu > 1e-9:
        u = delta / mu
        var = float(u @ cov @ u)
    else:
        var = float(np.trace(cov) / 2.0)
    s = float(np.sqrt(max(var, 0.0)))
    d = np.abs(mu + np.sqrt(2.0) * s * _GH_X)  # folding: the sign of d is lost
    return float(np.sum(_GH_W / (1.0 + gamma * d * d)) / np.sqrt(np.pi))


def semantic_prior(labels_i: ArrayLike, labels_j: ArrayLike) -> float:
    """p_s of eq. 10-11 with a uniform label saliency: cosine similarity of the label distributions."""
    a = np.asarray(labels_i, dtype=float)
    b = np.asarray(labels_j, dtype=float)
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na == 0.0 or nb == 0.0:
        return 0.0
    return float(np.clip(a @ b / (na * nb), 0.0, 1.0))


def sample_edges(
    probabilities: dict[int, float], *, rng: np.random.Generator, max_edges: int
) -> list[int]:
    """Sample each candidate independently (eq. 7a); keep at most ``max_edges``, most probable first."""
    order = sorted(probabilities, key=lambda r: (-probabilities[r], r))
    draws = rng.random(len(order))
    chosen = [r for r, u in zip(order, draws) if u < probabilities[r]]
    return chosen[:max_edges]


@dataclass(frozen=True)
class EdgeRound:
    """One proposal round from region R_i (eq. 7a): the edges sampled and what their scan matches start from.

    ``excluded`` is the current region R_c left out of the round (-1 for none), ``mean_node`` R_i's mean node and
    ``existing`` its neighbours, all as they were before the round (the merge test reads them too)."""

    region: int
    excluded: int
    mean_node: int
    existing: frozenset[int]
    sampled: list[int]
    ends: dict[int, tuple[int, int]]  # candidate R_j → (node of R_i, node of R_j) between which d is measured
    windows: dict[int, tuple[float, float]]  # candidate R_j → correlative search half-width (m, deg)
    guesses: dict[int, FloatArray]  # candidate R_j → estimate its match starts from, when not the particle's
    sources: dict[int, ProposalSource] = field(default_factory=dict)  # candidate R_j → who proposed it (trace)
    place_distances: dict[int, float] = field(default_factory=dict)  # appearance candidate → descriptor distance
    # appearance candidate the spatial prior also proposed → the spatial proposal's (ends, window) it displaced
    # (place_recognition.spatial_fallback; mapping/filter/place_fallback.py)
    displaced: dict[int, tuple[tuple[int, int], tuple[float, float]]] = field(default_factory=dict)


def proposes_from_current(p: Particle, region: int, config: EdgeProposalConfig) -> bool:
    """Beyond the paper: whether a region that keeps growing (a long corridor) proposes edges from itself now
    (every ``current_proposals_every`` nodes), so loop closures do not wait for the next split."""
    every = config.current_proposals_every
    return every > 0 and len(p.topology.members[region]) % every == 0


def search_window(rel_cov: FloatArray, config: SearchWindowConfig) -> tuple[float, float]:
    """Correlative window (m, deg) for matching two mean nodes: 3 sigma of their relative pose, clipped (with
    ``grow_xy_max`` at the grown bounds)."""
    s_xy = 3.0 * float(np.sqrt(max(np.linalg.eigvalsh(rel_cov[:2, :2])[-1], 0.0)))
    s_th = 3.0 * float(np.degrees(np.sqrt(max(rel_cov[2, 2], 0.0))))
    xy_max, th_max = config.xy_max, config.theta_max_deg
    if config.grow_xy_max is not None:  # the covariance-grown search (candidate_radius)
        xy_max = max(config.grow_xy_max, xy_max)
        th_max = max(config.grow_theta_max_deg, th_max)
    return (
        float(np.clip(s_xy, config.xy_min, xy_max)),
        float(np.clip(s_th, config.theta_min_deg, th_max)),
    )


def candidate_radius(p: Particle, mi: int, config: SemmapConfig) -> float:
    """How far (estimated distance) a region-edge candidate may lie from R_i: ``edges.radius``, plus with
    ``search_window.grow_xy_max`` 3 sigma of the marginal position of R_i's mean node ``mi``: the uncertainty the pose
    graph accumulated since the last closure (a closure shrinks it again), as Karto's and Cartographer's loop searches
    widen with it."""
    if config.search_window.grow_xy_max is None:
        return config.edges.radius
    cov = p.poses.marginal_covariance(mi, frame="world")[:2, :2]
    return config.edges.radius + 3.0 * float(np.sqrt(max(np.linalg.eigvalsh(cov)[-1], 0.0)))


def summed_cov(p: Particle, a: int, b: int) -> FloatArray:
    """Σ_a + Σ_b of the two nodes' map-frame marginals: an over-estimate of their relative uncertainty
    that also covers odometry more wrong than its noise model (registered edges are over-confident)."""
    return p.poses.marginal_covariance(a, frame="world") + p.poses.marginal_covariance(b, frame="world")


def anchor_node(p: Particle, rj: int, mi: int, config: EdgeProposalConfig) -> int:
    """R_j's end of a proposed edge from R_i (mean node ``mi``): R_j's mean node (the paper, eq. 8-9), or
    with ``distance = "nearest_node"`` R_j's node nearest to ``mi`` (a revisit covers part of a
    long region, whose mean node may lie far from it)."""
    members = p.topology.members[rj]
    if config.distance == "mean_nodes":
        return p.topology.mean_node(rj, p.est)
    d = ((p.est[members, :2] - p.est[mi, :2]) ** 2).sum(axis=1)
    return members[int(np.argmin(d))]


def edge_ends(p: Particle, ri: int, rj: int, mi: int, config: EdgeProposalConfig) -> tuple[int, int]:
    """The nodes of R_i and R_j between which eq. 8-9 measure the distance: ``mi`` and R_j's anchor
    (:func:`anchor_node`), or with ``distance = "nearest_pair"`` the two regions' closest nodes
    (a revisit may touch an earlier region far from both regions' centres)."""
    if config.distance != "nearest_pair":
        return mi, anchor_node(p, rj, mi, config)
    a, b = p.topology.members[ri], p.topology.members[rj]
    d = ((p.est[a, None, :2] - p.est[None, b, :2]) ** 2).sum(axis=2)
    i, j = np.unravel_index(int(np.argmin(d)), d.shape)
    return a[int(i)], b[int(j)]


class EdgeProposals:
    """Samples a round of region edges from R_i (eq. 7a) for one particle; holds the tour's place index
    (``place_recognition.enabled``, built on first use), which every particle shares."""

    def __init__(self, config: SemmapConfig, evidence: SharedEvidence, trace: Trace) -> None:
        self.config = config
        self.evidence = evidence
        self.trace = trace
        self._places: PlaceRecognizer | None = None

    def propose(
        self, p: Particle, ri: int, *, rng: np.random.Generator, exclude_current: bool, merge: bool, at_finish: bool
    ) -> EdgeRound:
        """Candidates R_j (not R_i, not the current region unless ``exclude_current`` is off, not already
        adjacent, within ``edges.radius``) with their p_x · p_s; every draw of eq. 7a, of which the most probable
        ``edges.max_proposals`` are sampled. ``merge`` and ``at_finish`` are recorded in the trace."""
        cfg = self.config.edges
        places = self.config.place_recognition
        window = self.config.search_window
        topo = p.topology
        rc = topo.current_region if exclude_current else -1
        mi = topo.mean_node(ri, p.est)
        existing = topo.neighbours(ri)
        labels_i = p.semantics.label_distribution(ri)
        probs: dict[int, float] = {}
        windows: dict[int, tuple[float, float]] = {}
        ends: dict[int, tuple[int, int]] = {}
        sources: dict[int, ProposalSource] = {}
        radius = candidate_radius(p, mi, self.config)
        for rj in topo.regions():
            if rj in (ri, rc) or rj in existing:
                continue
            ni, nj = edge_ends(p, ri, rj, mi, cfg)
            d = np.hypot(*(p.est[ni, :2] - p.est[nj, :2]))
            if d <= radius:
                ends[rj] = (ni, nj)
                sources[rj] = "spatial" if d <= cfg.radius else "grown"
        covs = p.poses.relative_covariances(list(ends.values()))  # one joint marginal for all candidates
        for (rj, (ni, nj)), rel_cov in zip(ends.items(), covs):
            px = spatial_prior(p.est[ni], p.est[nj], rel_cov[:2, :2], gamma=cfg.gamma)
            ps = semantic_prior(labels_i, p.semantics.label_distribution(rj))
            ps = cfg.semantic_prior_floor + (1.0 - cfg.semantic_prior_floor) * ps
            probs[rj] = px * ps
            windows[rj] = search_window(summed_cov(p, ni, nj), window)
        guesses: dict[int, FloatArray] = {}  # a candidate's estimate moved to its appearance match (place_recognition)
        place_distances: dict[int, float] = {}
        displaced: dict[int, tuple[tuple[int, int], tuple[float, float]]] = {}
        if places.enabled:  # appearance overrides the spatial guess, which is what drift makes wrong
            for rj, (ni, nj, moved, dist) in self._place_candidates(p, ri, skip={ri, rc, *existing}).items():
                if rj in ends:
                    displaced[rj] = (ends[rj], windows[rj])
                ends[rj], probs[rj], guesses[rj] = (ni, nj), max(probs.get(rj, 0.0), places.prior), moved
                windows[rj] = (window.xy_max, window.theta_min_deg)
                sources[rj] = {"spatial": "place+spatial", "grown": "place+grown"}.get(sources.get(rj, ""), "place")
                place_distances[rj] = dist
        # Every draw of eq. 7a, then the most probable max_proposals of them (what sample_edges keeps).
        drawn = sample_edges(probs, rng=rng, max_edges=len(probs))
        sampled = drawn[: cfg.max_proposals]
        if self.trace:
            self.trace.emit(EdgesProposed(
                particle=p.id, region=ri, excluded=rc,
                candidates=tuple(sorted(probs.items(), key=lambda kv: (-kv[1], kv[0]))), drawn=tuple(drawn),
                sampled=tuple(sampled), merge=merge, at_finish=at_finish,
            ))  # fmt: skip
        return EdgeRound(ri, rc, mi, frozenset(existing), sampled, ends, windows, guesses, sources, place_distances,
                         displaced)

    def _place_candidates(
        self, p: Particle, ri: int, *, skip: set[int]
    ) -> dict[int, tuple[int, int, FloatArray, float]]:
        """Beyond the paper: regions proposed by appearance (:mod:`mapping.filter.place_recognition`), at any
        distance. For each region some node of R_i looks like (the best-matching pair first, at most
        ``edges.max_proposals``, and ``place_recognition.max_proposals_per_round`` when set; with
        ``place_recognition.remember_refusals`` no pair refused before): the pair of nodes and
        the particle's estimate with R_i moved rigidly onto the match (R_i's node on the other's position, turned by
        the descriptor's heading), from which the scan match starts, and the pair's descriptor distance."""
        cfg = self.config.place_recognition
        places = self._places
        if places is None:
            places = self._places = PlaceRecognizer(
                PlaceIndex(submap_nodes=cfg.submap_nodes, max_range=cfg.max_range), cfg.max_distance,
                cfg.min_separation, cfg.candidates,
                max_heading_gap_deg=cfg.max_heading_gap_deg,
            )  # fmt: skip
        nodes = self.evidence.nodes
        if places.chain_length < len(nodes):  # catch_up reads only the nodes it has not yet chained
            relatives = [self.evidence.store.odometry_edge(k)[0] for k in range(len(nodes))]
            places.catch_up(relatives, [n.points for n in nodes])
        members = p.topology.members[ri]
        # Beyond the paper, a speed option (place_recognition.remember_refusals): pairs refused before are left out.
        refused = self.evidence.refused_places if cfg.remember_refusals is not None else None
        best: dict[int, tuple[float, int, int, float]] = {}
        for n in members:
            for m in places.matches(n):
                rj = p.topology.region_of[m.node]
                if refused is not None and (n, m.node) in refused:
                    continue
                if rj not in skip and (rj not in best or m.distance < best[rj][0]):
                    best[rj] = (m.distance, n, m.node, m.yaw)
        out: dict[int, tuple[int, int, FloatArray, float]] = {}
        keep = self.config.edges.max_proposals
        if cfg.max_proposals_per_round is not None:
            # Beyond the paper, a speed cap (place_recognition.max_proposals_per_round): the nearest descriptors only.
            keep = min(keep, cfg.max_proposals_per_round)
        for rj, (dist, ni, nj, yaw) in sorted(best.items(), key=lambda kv: (kv[1][0], kv[0]))[:keep]:
            move = compose(compose(p.est[nj], np.array([0.0, 0.0, yaw])), inverse(p.est[ni]))
            moved = p.est.copy()
            moved[members] = compose(move, p.est[members])
            out[rj] = (ni, nj, moved, dist)
        return out
