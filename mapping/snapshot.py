"""The map as the mapper publishes it: an immutable read model for the server, the viewer and the exporters.

:meth:`SemanticGraphMapper.snapshot <mapping.semantic_graph.SemanticGraphMapper.snapshot>` returns a
:class:`MapSnapshot`: the nodes with their scans, every particle's poses, regions (their nodes and their category
and label distributions) and region edges, the particles' weights and counters, and the per-scan trajectory.

It is built by :func:`build_snapshot`, the one place that reads the mapper's particles, at most once per mapper
step: the mapper bumps a version counter whenever an event or ``finish()`` may change a particle, and a scan
between nodes only adds to the scan track. Nothing in it changes afterwards: frozen dataclasses, tuples, and numpy
arrays that cannot be written. Readers (``server/views.py``, ``server/scene.py``, :mod:`mapping.map_export`)
therefore never see a half-applied step and never reach into a particle's topology, pose graph or semantic layer.
The classes compare by identity (they hold arrays); a newer snapshot shares the older one's unchanged nodes.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import partial
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from mapping.config import SemmapConfig
from mapping.events import ScanEvent

if TYPE_CHECKING:
    from mapping.filter.node_store import NodeStore
    from mapping.language.parser import UtteranceParse
    from mapping.filter.particle import Particle
    from mapping.semantic_graph import SemanticGraphMapper

FloatArray = NDArray[np.float64]


def frozen_array(a: np.ndarray, *, copy: bool = True) -> np.ndarray:
    """``a`` (a copy, or with ``copy=False`` a view of it) that cannot be written through."""
    out = np.array(a, copy=True) if copy else a.view()
    out.flags.writeable = False
    return out


@dataclass(frozen=True, eq=False)
class NodeSnapshot:
    """One topology node: id, time, the scan's returned points in the base frame ``(m, 2)`` and the scan itself."""

    id: int
    t: float
    points: FloatArray
    scan: ScanEvent = field(repr=False)


@dataclass(frozen=True, eq=False)
class RegionSnapshot:
    """One region of a particle: its nodes (ascending) and its marginals P(C_r | ·), P(Λ_r | ·) (§IV-C) over the
    particle's ``categories`` and ``labels``, as the semantic layer returns them (not renormalised)."""

    id: int
    nodes: tuple[int, ...]
    category: FloatArray
    labels: FloatArray


@dataclass(frozen=True, eq=False)
class ParticleSnapshot:
    """One particle P = {G, X, S, w}: its topology G (``region_of``, ``regions``, ``region_edges``), the iSAM2 mean
    of every node ``poses`` ``(n, 3)``, its semantic marginals per region, and its weights and counters.

    ``weight`` is the normalised filter weight; ``log_weight`` the cumulative log-likelihood of the lineage, which
    picks the ML particle. ``signature`` names the topology up to region ids (:func:`topology_signature`): two
    particles with equal signatures hold the same partition of the nodes and the same region edges.
    """

    id: int
    weight: float
    log_weight: float
    poses: FloatArray
    region_of: tuple[int, ...]
    regions: tuple[RegionSnapshot, ...]
    region_edges: tuple[tuple[int, int], ...]
    categories: tuple[str, ...]
    labels: tuple[str, ...]
    edges_tried: int
    edges_accepted: int
    merges: int
    signature: str
    _by_id: Mapping[int, RegionSnapshot] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_by_id", MappingProxyType({r.id: r for r in self.regions}))

    def region(self, region: int) -> RegionSnapshot:
        """The region of id ``region`` (KeyError when the particle has none)."""
        return self._by_id[region]


@dataclass(frozen=True)
class ClauseSnapshot:
    """One clause of an utterance as the ML particle grounded it: the label, the referent regions with
    P(Φ = 1), or why it attached nothing (``skipped``)."""

    label: str
    regions: tuple[tuple[int, float], ...]
    skipped: str | None


@dataclass(frozen=True)
class UtteranceSnapshot:
    """An utterance the mapper heard (``index`` in arrival order), the node it was said at (-1: before the first),
    whether it was taken back, and its latest grounding in the ML particle (None when it was not grounded: said
    before the first node, rejected by the parser, or language off)."""

    index: int
    t: float
    text: str
    node: int
    withdrawn: bool
    grounding: tuple[ClauseSnapshot, ...] | None
    #: the narration's parse of ``text`` (a :class:`~mapping.language.parser.UtteranceParse`; None: language off)
    parse: UtteranceParse | None = None


@dataclass(frozen=True, eq=False)
class ScanPoses:
    """Every scan of the tour (node scans and the scans between them): time ``(s,)``, node ``(s,)``, and its pose
    in that node's frame ``(s, 3)``, registered to the node's scan where ICP converges (``registered``), the
    odometry between the two otherwise."""

    t: FloatArray
    node: NDArray[np.int64]
    relative: FloatArray
    registered: NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class ScanTrack:
    """The first ``count`` scans of the tour, read on demand (:meth:`poses`).

    Registering a scan to its node's scan is an ICP each, paid once per scan when the per-scan trajectory is first
    asked for and never on the mapping path (:meth:`NodeStore.scan_relatives
    <mapping.filter.node_store.NodeStore.scan_relatives>` keeps the results). So :meth:`poses` reads the
    mapper's evidence on its first call: make it where the mapper runs, between its steps (the server's mapper
    host does). The scans of a snapshot never change, so the answer is the same whenever it is asked.
    """

    count: int
    _read: Callable[[int], ScanPoses] = field(repr=False)
    _memo: list[ScanPoses] = field(default_factory=list, repr=False)

    def poses(self) -> ScanPoses:
        if not self._memo:
            self._memo.append(self._read(self.count))
        return self._memo[0]


@dataclass(frozen=True, eq=False)
class MapSnapshot:
    """The whole map after one mapper step (``version``): nodes, particles (index = particle id), the ML
    particle, the filter's effective-sample-size history and the per-scan trajectory."""

    version: int
    config: SemmapConfig = field(repr=False)
    nodes: tuple[NodeSnapshot, ...]
    particles: tuple[ParticleSnapshot, ...]
    ml_index: int
    ess_history: tuple[float, ...]
    resamples: int
    scans: ScanTrack = field(repr=False)
    utterances: tuple[UtteranceSnapshot, ...] = ()

    @property
    def ml(self) -> ParticleSnapshot:
        """The maximum-likelihood particle: highest cumulative log-weight, ties to the lowest id (the contract)."""
        return self.particles[self.ml_index]


def topology_signature(region_of: tuple[int, ...], edges: tuple[tuple[int, int], ...]) -> str:
    """16 hex digits naming a topology up to its region ids: regions renumbered in the order of their first
    node, then the node partition and the renumbered edges hashed (blake2b)."""
    if not region_of:
        return hashlib.blake2b(b"", digest_size=8).hexdigest()
    ids, first, inverse = np.unique(np.asarray(region_of, dtype=np.int64), return_index=True, return_inverse=True)
    rank = np.empty(len(ids), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(len(ids))
    pairs = rank[np.searchsorted(ids, np.asarray(edges, dtype=np.int64).reshape(-1, 2))]
    pairs = np.sort(pairs, axis=1)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    h = hashlib.blake2b(rank[inverse].tobytes(), digest_size=8)
    h.update(pairs.tobytes())
    return h.hexdigest()


def _particle(p: Particle, weight: float) -> ParticleSnapshot:
    topo, sem = p.topology, p.semantics
    region_of = tuple(topo.region_of)
    edges = tuple(sorted(topo.adjacency()))
    regions = tuple(
        # The layer returns fresh arrays: frozen as they are.
        RegionSnapshot(id=r, nodes=tuple(topo.members[r]), category=frozen_array(sem.category_distribution(r),
                       copy=False), labels=frozen_array(sem.label_distribution(r), copy=False))
        for r in topo.regions()
    )  # fmt: skip
    return ParticleSnapshot(
        id=p.id, weight=weight, log_weight=float(p.cumulative), poses=frozen_array(p.est), region_of=region_of,
        regions=regions, region_edges=edges, categories=tuple(sem.categories), labels=tuple(sem.labels),
        edges_tried=p.edges_tried, edges_accepted=p.edges_accepted, merges=p.merges,
        signature=topology_signature(region_of, edges),
    )  # fmt: skip


def _scan_poses(ev: NodeStore, count: int) -> ScanPoses:
    rel = ev.scan_relatives()[:count] if count else np.zeros((0, 3))
    return ScanPoses(
        t=frozen_array(np.asarray(ev.scan_t[:count], dtype=np.float64)),
        node=frozen_array(np.asarray(ev.scan_node[:count], dtype=np.int64)),
        relative=frozen_array(rel),
        registered=frozen_array(np.asarray(ev.scan_registered[:count], dtype=bool)),
    )


def build_snapshot(mapper: SemanticGraphMapper, *, version: int, previous: MapSnapshot | None = None) -> MapSnapshot:
    """The mapper's state as a :class:`MapSnapshot` (the one place that reads particles for the readers).

    Poses, topologies and marginals are copied. Node scans are shared with the mapper as read-only views, and the
    nodes of ``previous`` (an earlier snapshot of the same mapper) are reused: a node never changes once made. A
    ``previous`` of the same ``version`` differs only in its scans (scans between nodes change no particle), so
    only the scan track is new.
    """
    scans = ScanTrack(count=len(mapper.evidence.store.scan_t), _read=partial(_scan_poses, mapper.evidence.store))
    if previous is not None and previous.version == version:
        return dataclasses.replace(previous, scans=scans)
    weights = mapper.weights()
    ml = mapper.ml_particle()
    kept = previous.nodes if previous is not None and len(previous.nodes) <= len(mapper.nodes) else ()
    nodes = kept + tuple(NodeSnapshot(id=n.id, t=n.t, points=frozen_array(n.points, copy=False), scan=n.scan)
                         for n in mapper.nodes[len(kept):])  # fmt: skip
    return MapSnapshot(
        version=version,
        config=mapper.config,
        nodes=nodes,
        particles=tuple(_particle(p, float(weights[i])) for i, p in enumerate(mapper.particles)),
        ml_index=next(i for i, p in enumerate(mapper.particles) if p is ml),
        ess_history=tuple(float(e) for e in mapper.ess_history),
        resamples=mapper.resamples,
        scans=scans,
        utterances=_utterances(mapper, ml.id),
    )


def _utterances(mapper: SemanticGraphMapper, ml_id: int) -> tuple[UtteranceSnapshot, ...]:
    heard = mapper.narration.heard if mapper.narration is not None else {}
    parses = mapper.narration.parses if mapper.narration is not None else {}
    out = []
    for k, (event, node) in enumerate(mapper.utterances):
        h = heard.get(f"utterance:{k}")
        clauses = h.groundings.get(ml_id) if h is not None else None
        grounding = None
        if clauses is not None and getattr(h.parse, "usable", True):
            grounding = tuple(
                ClauseSnapshot(label=g.label, regions=tuple((int(r), float(p)) for r, p in sorted(g.regions.items())),
                               skipped=g.skipped)
                for g in clauses
            )  # fmt: skip
        out.append(UtteranceSnapshot(index=k, t=float(event.t), text=event.text, node=int(node),
                                     withdrawn=k in mapper.withdrawn, grounding=grounding,
                                     parse=parses.get(f"utterance:{k}")))  # fmt: skip
    return tuple(out)
