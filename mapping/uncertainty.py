"""The filter's uncertainty over all its particles: distinct hypotheses and weighted marginals (issue 20).

The exported map is one particle (the ML one); the particle set is the filter's whole posterior (eq. 3-4). This
module answers from all of it, each particle counted with its normalised filter weight ``w_i``
(:meth:`~mapping.semantic_graph.SemanticGraphMapper.weights`):

- **Topology equality** (:func:`topology_key`): two particles hold the same topology when they partition the
  nodes into the same regions (the same node sets; region ids are ignored, since each particle numbers its own)
  and have the same region edges between those node sets (walked adjacency and accepted closures alike). A merge
  shows in the partition, a closure in the edges.
- **Hypotheses** (:meth:`ParticleBelief.hypotheses`): particles pooled by that key, their weights summed; the k
  most probable, each a full semantic map (the contract's document, built by :func:`mapping.map_export.semantic_map`
  from the group's representative, with every region's ``category`` and ``labels`` averaged over the group by
  weight) and a diff against the most probable one.
- **Marginals**: P(two nodes in one region) = Σ_i w_i [r_i(a) = r_i(b)]; P(two regions are one place) for node sets
  A and B = Σ_i w_i · share of pairs (a, b) ∈ A × B with r_i(a) = r_i(b); P(category | node or point) and
  P(label | node or point) = Σ_i w_i P_i(· | r_i(n)), where a point is placed at the node nearest to it in each
  particle's own pose estimate.
- **Where is X** (:meth:`ParticleBelief.where`): places are distinct regions (node sets) over all particles; a
  place's mass is Σ_i w_i P_i(Λ_r = X) over the particles holding it. *Evidence* for X is an utterance grounded as
  a label factor naming X in some particle; without one the answer says so (the masses then come from the
  category prior and the appearance classifiers alone).
- **Which region am I in** (:meth:`ParticleBelief.region_distribution`): the newest node's region, its node set
  pooled over particles, with each one's probability.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mapping.filter.particle import Particle
from mapping.provenance import region_provenance

if TYPE_CHECKING:
    from mapping.semantic_graph import SemanticGraphMapper

Partition = tuple[tuple[int, ...], ...]
NodePair = tuple[int, int]


@dataclass(frozen=True)
class TopologyKey:
    """A particle's topology without its region ids: regions as node sets (sorted by their first node) and region
    edges as pairs of those regions' first nodes, sorted."""

    partition: Partition
    edges: tuple[NodePair, ...]


def topology_key(p: Particle) -> TopologyKey:
    topo = p.topology
    first = {r: members[0] for r, members in topo.members.items() if members}
    partition = tuple(sorted(tuple(m) for m in topo.members.values() if m))
    edges = tuple(sorted((min(first[a], first[b]), max(first[a], first[b])) for a, b in topo.adjacency()))
    return TopologyKey(partition=partition, edges=edges)


def _closures(p: Particle) -> set[NodePair]:
    """Accepted (scan-matched) region edges as first-node pairs."""
    topo = p.topology
    first = {r: m[0] for r, m in topo.members.items() if m}
    return {(min(first[a], first[b]), max(first[a], first[b])) for a, b in topo.accepted if a in first and b in first}


@dataclass
class HypothesisDiff:
    """How a hypothesis differs from the most probable one, in this hypothesis's region ids (``top_*``: the most
    probable map's ids). ``joined``: a region here holding nodes of several top regions (a merge the top one does
    not make); ``divided``: a top region whose nodes lie in several regions here; ``closures_*``: accepted region
    edges only here / only in the top one, as region-id pairs of the map that holds them."""

    regions_only_here: list[int] = field(default_factory=list)
    regions_only_in_top: list[int] = field(default_factory=list)
    joined: list[dict[str, Any]] = field(default_factory=list)
    divided: list[dict[str, Any]] = field(default_factory=list)
    closures_only_here: list[NodePair] = field(default_factory=list)
    closures_only_in_top: list[NodePair] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "regions_only_here": self.regions_only_here,
            "regions_only_in_top": self.regions_only_in_top,
            "joined": self.joined,
            "divided": self.divided,
            "closures_only_here": [list(e) for e in self.closures_only_here],
            "closures_only_in_top": [list(e) for e in self.closures_only_in_top],
        }


@dataclass
class Hypothesis:
    """One distinct topology: its probability (Σ w_i of its particles), particle ids, the representative whose
    poses the map shows, whether it holds the ML particle, the map document and its diff against the top one."""

    probability: float
    particles: list[int]
    representative: int
    holds_ml: bool
    map: dict[str, Any]
    diff: HypothesisDiff

    def to_dict(self) -> dict[str, Any]:
        return {"probability": self.probability, "particles": self.particles, "representative": self.representative,
                "holds_ml": self.holds_ml, "map": self.map, "diff": self.diff.to_dict()}  # fmt: skip


def _region_ids(p: Particle) -> dict[tuple[int, ...], int]:
    return {tuple(m): r for r, m in p.topology.members.items() if m}


def diff(here: Particle, top: Particle) -> HypothesisDiff:
    """What ``here``'s topology changes against ``top``'s (see :class:`HypothesisDiff`)."""
    ids_here, ids_top = _region_ids(here), _region_ids(top)
    out = HypothesisDiff(
        regions_only_here=sorted(r for s, r in ids_here.items() if s not in ids_top),
        regions_only_in_top=sorted(r for s, r in ids_top.items() if s not in ids_here),
    )
    top_of, here_of = top.topology.region_of, here.topology.region_of
    for r in sorted(here.topology.members):
        spans = sorted({top_of[n] for n in here.topology.members[r]})
        if len(spans) > 1:
            out.joined.append({"region": r, "top_regions": spans})
    for r in sorted(top.topology.members):
        spans = sorted({here_of[n] for n in top.topology.members[r]})
        if len(spans) > 1:
            out.divided.append({"top_region": r, "regions": spans})
    c_here, c_top = _closures(here), _closures(top)
    out.closures_only_here = sorted(tuple(sorted((here_of[a], here_of[b]))) for a, b in c_here - c_top)  # type: ignore[misc]
    out.closures_only_in_top = sorted(tuple(sorted((top_of[a], top_of[b]))) for a, b in c_top - c_here)  # type: ignore[misc]
    return out


def _named(names: Sequence[str], probs: NDArray[np.float64]) -> dict[str, float]:
    total = float(np.sum(probs))
    return {n: float(v) / total for n, v in zip(names, probs)} if total > 0 else {}


def _mix(parts: list[tuple[float, dict[str, float]]]) -> dict[str, float]:
    """Σ w · d over named distributions (missing names count 0), in first-seen key order, normalised by Σ w."""
    total = sum(w for w, _ in parts)
    out: dict[str, float] = {}
    for w, d in parts:
        for k, v in d.items():
            out[k] = out.get(k, 0.0) + w * v
    return {k: v / total for k, v in out.items()} if total > 0 else out


class ParticleBelief:
    """Queries over every particle of ``mapper``, each weighted by its normalised filter weight (see the module
    doc for each definition). Reads the mapper as it is now; build a new one after the mapper moves on."""

    def __init__(self, mapper: SemanticGraphMapper) -> None:
        self.mapper = mapper
        self.particles: list[Particle] = list(mapper.particles)
        self.weights: NDArray[np.float64] = np.asarray(mapper.weights(), dtype=float)
        self.ml = mapper.ml_particle()

    def provenance(self, region: int) -> dict[str, Any]:
        """The factors behind ``region`` of the ML particle and their exact effects (:mod:`mapping.provenance`)."""
        return region_provenance(self.mapper, region)

    @property
    def n_nodes(self) -> int:
        return len(self.mapper.nodes)

    def _check_node(self, node: int, field: str = "node") -> None:
        if not 0 <= node < self.n_nodes:
            raise ValueError(f"{field}: {node} is not a node (the map has {self.n_nodes}, from 0)")

    # -- hypotheses ---------------------------------------------------------------------------
    def groups(self) -> list[tuple[float, list[int]]]:
        """(probability, particle indices) per distinct topology, most probable first (ties: lowest particle id)."""
        pooled: dict[TopologyKey, list[int]] = {}
        for i, p in enumerate(self.particles):
            pooled.setdefault(topology_key(p), []).append(i)
        out = [(float(sum(self.weights[i] for i in idx)), idx) for idx in pooled.values()]
        out.sort(key=lambda g: (-g[0], min(self.particles[i].id for i in g[1])))
        return out

    def _representative(self, idx: list[int]) -> Particle:
        """The group's particle the contract would export among them: highest cumulative log-weight, lowest id."""
        return max((self.particles[i] for i in idx), key=lambda p: (p.cumulative, -p.id))

    def hypotheses(self, k: int, *, input_digest: str) -> list[Hypothesis]:
        """The ``k`` most probable distinct topologies as :class:`Hypothesis` (probabilities sum to at most 1)."""
        from mapping.map_export import semantic_map

        if k < 1:
            raise ValueError(f"k: must be at least 1, got {k}")
        if not self.n_nodes:
            return []
        groups = self.groups()
        top = self._representative(groups[0][1])
        out = []
        for prob, idx in groups[:k]:
            rep = self._representative(idx)
            doc = semantic_map(self.mapper, input_digest=input_digest, among=idx).to_dict()
            for region in doc["regions"]:
                region["category"], region["labels"] = self._pooled_region(idx, region["nodes"][0], region["labels"])
            out.append(Hypothesis(
                probability=prob, particles=sorted(self.particles[i].id for i in idx), representative=rep.id,
                holds_ml=any(self.particles[i] is self.ml for i in idx), map=doc, diff=diff(rep, top),
            ))  # fmt: skip
        return out

    def hypotheses_document(self, k: int, *, input_digest: str) -> dict[str, Any]:
        """``{"k", "distinct", "total_probability", "hypotheses": [...]}``: :meth:`hypotheses` as JSON-ready data
        (what ``GET .../hypotheses`` and ``semmap map --hypotheses`` write), with the count of distinct topologies
        among all particles and the probability the k shown hold together."""
        shown = self.hypotheses(k, input_digest=input_digest)
        return {"k": k, "distinct": len(self.groups()) if self.n_nodes else 0,
                "total_probability": float(sum(h.probability for h in shown)),
                "hypotheses": [h.to_dict() for h in shown]}  # fmt: skip

    def _pooled_region(self, idx: list[int], node: int, shown: dict[str, float]) -> tuple[dict[str, float], dict[str, float]]:
        """A region's category and labels averaged over the group's particles (they hold the same node set); the
        labels keep the names the exporter kept (non-negligible mass), renormalised."""
        cats, labs = [], []
        for i in idx:
            p = self.particles[i]
            r, w = p.topology.region_of[node], float(self.weights[i])
            cats.append((w, _named(p.semantics.categories, p.semantics.category_distribution(r))))
            labs.append((w, _named(p.semantics.labels, p.semantics.label_distribution(r))))
        if sum(w for w, _ in cats) <= 0:  # a group of weight 0: plain average
            cats, labs = [(1.0, d) for _, d in cats], [(1.0, d) for _, d in labs]
        lab = _mix(labs)
        kept = {n: lab.get(n, 0.0) for n in shown}
        total = sum(kept.values())
        return _mix(cats), ({n: v / total for n, v in kept.items()} if total > 0 else shown)

    # -- marginals ----------------------------------------------------------------------------
    def same_region(self, a: int, b: int) -> float:
        """P(nodes ``a`` and ``b`` lie in one region)."""
        self._check_node(a, "a")
        self._check_node(b, "b")
        return float(sum(w for p, w in zip(self.particles, self.weights) if p.topology.region_of[a] == p.topology.region_of[b]))

    def same_place(self, first: Sequence[int], second: Sequence[int]) -> float:
        """P(two regions, given as node sets, are one place): the weighted share of node pairs across them that
        share a region."""
        if not first or not second:
            raise ValueError("regions: both node sets must be non-empty")
        for n in (*first, *second):
            self._check_node(n, "nodes")
        total = 0.0
        for p, w in zip(self.particles, self.weights):
            r = p.topology.region_of
            ra = np.array([r[n] for n in first])
            rb = np.array([r[n] for n in second])
            total += float(w) * float((ra[:, None] == rb[None, :]).mean())
        return total

    def _node_in(self, p: Particle, node: int | None, point: tuple[float, float] | None) -> int:
        if point is None:
            assert node is not None
            return node
        d = ((p.est[:, :2] - np.asarray(point, dtype=float)) ** 2).sum(axis=1)
        return int(np.argmin(d))

    def _at(self, kind: str, node: int | None, point: tuple[float, float] | None) -> dict[str, float]:
        if (node is None) == (point is None):
            raise ValueError("node, point: give exactly one")
        if node is not None:
            self._check_node(node)
        if not self.n_nodes:
            return {}
        parts = []
        for p, w in zip(self.particles, self.weights):
            r = p.topology.region_of[self._node_in(p, node, point)]
            sem = p.semantics
            dist = sem.category_distribution(r) if kind == "category" else sem.label_distribution(r)
            parts.append((float(w), _named(sem.categories if kind == "category" else sem.labels, dist)))
        return _mix(parts)

    def category(self, *, node: int | None = None, point: tuple[float, float] | None = None) -> dict[str, float]:
        """P(category | the region of ``node``, or of the place at ``point`` (x, y)) over all particles."""
        return self._at("category", node, point)

    def label(self, *, node: int | None = None, point: tuple[float, float] | None = None) -> dict[str, float]:
        """P(label | the region of ``node`` or of ``point``) over all particles."""
        return self._at("label", node, point)

    # -- queries ------------------------------------------------------------------------------
    def _top_ids(self) -> dict[tuple[int, ...], int]:
        groups = self.groups()
        return _region_ids(self._representative(groups[0][1])) if groups else {}

    def _place(self, nodes: tuple[int, ...], mass: float, support: float, centre: NDArray[np.float64],
               top: dict[tuple[int, ...], int]) -> dict[str, Any]:
        return {"nodes": list(nodes), "p": mass, "support": support, "centre": [float(c) for c in centre],
                "region": top.get(nodes)}  # fmt: skip

    def heard(self, label: str) -> int:
        """How many live utterances are grounded, in some particle, as a label factor naming ``label``."""
        narration = self.mapper.narration
        if narration is None:
            return 0
        want = " ".join(label.lower().split())
        count = 0
        for key in narration.heard:
            if any(" ".join(word.lower().split()) == want
                   for p in self.particles for _, _, word, _ in p.semantics.label_factors(key)):
                count += 1
        return count

    def known(self, label: str) -> bool:
        """Whether ``label`` is a label value of some particle's semantic layer."""
        return any(label in p.semantics.labels for p in self.particles)

    def vocabulary(self) -> list[str]:
        """Every label value some particle has: the first particle's in its order, then the others' new ones."""
        seen: dict[str, None] = {}
        for p in self.particles:
            seen.update(dict.fromkeys(p.semantics.labels))
        return list(seen)

    def ml_where(self, label: str) -> list[dict[str, Any]]:
        """The ML particle's regions ranked by P(Λ_r = ``label``), each ``{"region", "p", "centre"}`` (its nodes' mean
        position); empty when the ML particle has no such label value."""
        ml = self.ml
        if label not in ml.semantics.labels:
            return []
        j = ml.semantics.labels.index(label)
        out = [{"region": r, "p": float(ml.semantics.label_distribution(r)[j]),
                "centre": [float(c) for c in ml.est[ml.topology.members[r], :2].mean(axis=0)]}
               for r in ml.topology.regions() if ml.topology.members[r]]  # fmt: skip
        out.sort(key=lambda d: (-d["p"], d["region"]))
        return out

    def where(self, label: str) -> WhereResult:
        """Places ranked by their probability mass for ``label`` over all particles (see the module doc)."""
        heard = self.heard(label)
        if not self.n_nodes:
            return WhereResult(label=label, known=self.known(label), heard=heard, places=[], ml_regions=[])
        mass: dict[tuple[int, ...], float] = {}
        support: dict[tuple[int, ...], float] = {}
        centre: dict[tuple[int, ...], NDArray[np.float64]] = {}
        for p, w in zip(self.particles, self.weights):
            j = p.semantics.labels.index(label) if label in p.semantics.labels else None
            for r, members in p.topology.members.items():
                if not members:
                    continue
                s = tuple(members)
                pr = float(p.semantics.label_distribution(r)[j]) if j is not None else 0.0
                mass[s] = mass.get(s, 0.0) + float(w) * pr
                support[s] = support.get(s, 0.0) + float(w)
                centre[s] = centre.get(s, np.zeros(2)) + float(w) * p.est[members, :2].mean(axis=0)
        top = self._top_ids()
        places = [self._place(s, mass[s], support[s], centre[s] / support[s] if support[s] > 0 else centre[s], top)
                  for s in mass]  # fmt: skip
        places.sort(key=lambda d: (-d["p"], d["nodes"][0]))
        return WhereResult(label=label, known=self.known(label), heard=heard, places=places, ml_regions=self.ml_where(label))

    def region_distribution(self, node: int | None = None) -> list[dict[str, Any]]:
        """The region of ``node`` (default: the newest, where the robot is) over all particles: one entry per
        distinct node set with its probability, its region id in the most probable map (or None) and its category
        and labels averaged over the particles holding it; most probable first."""
        if not self.n_nodes:
            return []
        n = self.n_nodes - 1 if node is None else node
        self._check_node(n)
        pooled: dict[tuple[int, ...], list[int]] = {}
        for i, p in enumerate(self.particles):
            pooled.setdefault(tuple(p.topology.members[p.topology.region_of[n]]), []).append(i)
        top = self._top_ids()
        out = []
        for nodes, idx in pooled.items():
            prob = float(sum(self.weights[i] for i in idx))
            cats, labs = [], []
            for i in idx:
                p, w = self.particles[i], max(float(self.weights[i]), 1e-300)
                r = p.topology.region_of[n]
                cats.append((w, _named(p.semantics.categories, p.semantics.category_distribution(r))))
                labs.append((w, _named(p.semantics.labels, p.semantics.label_distribution(r))))
            cat, lab = _mix(cats), _mix(labs)
            out.append({"nodes": list(nodes), "p": prob, "region": top.get(nodes), "category": cat, "labels": lab,
                        "top_category": max(cat, key=cat.__getitem__) if cat else "",
                        "top_label": max(lab, key=lab.__getitem__) if lab else ""})  # fmt: skip
        out.sort(key=lambda d: (-d["p"], d["nodes"][0]))
        return out


@dataclass
class WhereResult:
    """The answer to "where is ``label``": ``known`` (a label value of some particle), ``heard`` (utterances naming
    it, see :meth:`ParticleBelief.heard`), ``places`` ranked by mass (each: nodes, p, support = Σ w of the
    particles holding that region, centre = their weighted mean of its node positions, region = its id in the most
    probable map or None); ``ml_regions`` the ML particle's ranking (:meth:`ParticleBelief.ml_where`)."""

    label: str
    known: bool
    heard: int
    places: list[dict[str, Any]]
    ml_regions: list[dict[str, Any]]

    @property
    def evidence(self) -> bool:
        return self.heard > 0

    def to_dict(self) -> dict[str, Any]:
        return {"label": self.label, "known": self.known, "heard": self.heard, "evidence": self.evidence,
                "places": self.places, "regions": self.ml_regions}  # fmt: skip
