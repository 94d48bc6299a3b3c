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

import bisect
import dataclasses
import hashlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import partial
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from mapping.candidate_regions import CandidateBelief, candidate_beliefs
from mapping.config import SemmapConfig
from mapping.events import ScanEvent
from mapping.semantic_layer import UniformSemantics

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
    """One clause of an utterance as the ML particle grounded it: the label, the regions of the current map that
    hold its label factors with P(Φ = 1) (the ids the region's provenance uses), or why it attached nothing
    (``skipped``)."""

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
    history: MapHistory | None = field(default=None, repr=False)
    #: ``language.candidate_regions``: the ML particle's candidate regions (rooms seen through a door, never
    #: entered) with their label and category beliefs (:func:`mapping.candidate_regions.candidate_beliefs`)
    candidates: tuple[CandidateBelief, ...] = ()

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
        history=mapper.history.view(),
        candidates=_candidates(mapper, ml),
    )


def _candidates(mapper: SemanticGraphMapper, ml: Particle) -> tuple[CandidateBelief, ...]:
    if mapper.narration is None:
        return ()
    return tuple(dataclasses.replace(b, category=frozen_array(b.category, copy=False),
                                     label=frozen_array(b.label, copy=False))
                 for b in candidate_beliefs(ml, mapper.narration))


def _current_regions(ml: Particle, key: str, label: str | None) -> tuple[tuple[int, float], ...]:
    """The regions of the ML particle that hold utterance ``key``'s label factors naming ``label`` now, each with
    its largest P(Φ = 1): what the region's provenance lists. A grounding's own region ids are those of the moment
    it was made (a later split gives the node's side a new id), and ``HeardUtterance.groundings`` is keyed by
    particle slot, which resampling hands to a copy of another particle: neither is the current map's."""
    regions: dict[int, float] = {}
    region_of = ml.topology.region_of
    for _, node, word, rho in ml.semantics.label_factors(key):
        if word == label and 0 <= node < len(region_of):
            regions[int(region_of[node])] = max(regions.get(int(region_of[node]), 0.0), float(rho))
    return tuple(sorted(regions.items()))


def _utterances(mapper: SemanticGraphMapper, ml_id: int) -> tuple[UtteranceSnapshot, ...]:
    heard = mapper.narration.heard if mapper.narration is not None else {}
    parses = mapper.narration.parses if mapper.narration is not None else {}
    ml = next(p for p in mapper.particles if p.id == ml_id)
    keeps_factors = not isinstance(ml.semantics, UniformSemantics)  # a uniform layer keeps no factor to read
    out = []
    for k, (event, node) in enumerate(mapper.utterances):
        h = heard.get(f"utterance:{k}")
        clauses = h.groundings.get(ml_id) if h is not None else None
        grounding = None
        if clauses is not None and getattr(h.parse, "usable", True):
            grounding = tuple(
                ClauseSnapshot(label=g.label, skipped=g.skipped, regions=_current_regions(ml, h.key, g.label)
                               if keeps_factors else tuple((int(r), float(p)) for r, p in sorted(g.regions.items())))
                for g in clauses
            )  # fmt: skip
        out.append(UtteranceSnapshot(index=k, t=float(event.t), text=event.text, node=int(node),
                                     withdrawn=k in mapper.withdrawn, grounding=grounding,
                                     parse=parses.get(f"utterance:{k}")))  # fmt: skip
    return tuple(out)


# -- the filter's past beliefs -------------------------------------------------------------------------------------

#: A past step's poses stay within this distance (m) and angle (rad) of the filter's estimate at that step: a step
#: whose earlier poses all moved less than this stores its new node's pose only; one where any moved further (a
#: loop closure, a resample, another particle becoming the ML one) stores every pose (a keyframe).
HISTORY_POSE_TOLERANCE = (0.05, 0.02)
#: Every this many steps the full ``region_of`` is kept, so a step's topology is at most this many deltas away.
HISTORY_CHECKPOINT = 64


@dataclass(frozen=True, eq=False)
class _HistoryStep:
    """One recorded step (compact): the ML particle's scalars, the ``region_of`` entries that changed since the
    previous step, the region edges (the previous step's tuple object when unchanged), and poses (all of them when
    ``keyframe`` is this step's index, else the new node's)."""

    particle: int
    weight: float
    log_weight: float
    changed: NDArray[np.int32]
    values: NDArray[np.int32]
    edges: tuple[tuple[int, int], ...]
    keyframe: int
    poses: FloatArray
    counters: tuple[int, int, int]  # edges tried, edges accepted, merges
    names: tuple[tuple[str, ...], tuple[str, ...]]  # categories, labels (the previous step's objects when unchanged)
    regions: int


class HistoryRecorder:
    """The ML particle's belief after each node's pass of Algorithm 1, appended by the mapper (:meth:`record`) and
    read through :class:`MapHistory` views of a snapshot.

    Kept as deltas: per step the changed ``region_of`` entries, the region edges only when they changed, each
    region's category and label distributions only at the steps where they changed (float32), and poses as
    keyframes plus one new pose per step within :data:`HISTORY_POSE_TOLERANCE`. Append-only, so a view of the
    first ``count`` steps never changes.
    """

    def __init__(self) -> None:
        self._steps: list[_HistoryStep] = []
        self._checkpoints: list[NDArray[np.int32]] = []  # region_of at steps 0, HISTORY_CHECKPOINT, ...
        self._dist_steps: dict[int, list[int]] = {}  # region id -> the steps at which its distributions changed
        self._dist_values: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
        self._last_dist: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # the latest step's, by region id
        self._region_of = np.zeros(0, np.int32)
        self._poses = np.zeros((0, 3))  # the latest step's poses as reconstructed (within the tolerance)
        self._keyframe = -1

    def __len__(self) -> int:
        return len(self._steps)

    def record(self, p: Particle, weight: float) -> None:
        """Append the state of ``p`` (the ML particle, right after a node's pass) as the next step."""
        s = len(self._steps)
        now = _particle(p, weight)
        region_of = np.asarray(now.region_of, dtype=np.int32)
        old = self._region_of
        grown = np.concatenate([old, np.full(len(region_of) - len(old), -1, np.int32)])
        changed = np.flatnonzero(grown != region_of).astype(np.int32)
        self._region_of = region_of
        if s % HISTORY_CHECKPOINT == 0:
            self._checkpoints.append(frozen_array(region_of))
        dist: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for r in now.regions:
            cat, lab = r.category.astype(np.float32), r.labels.astype(np.float32)
            last = self._last_dist.get(r.id)
            if last is not None and np.array_equal(last[0], cat) and np.array_equal(last[1], lab):
                dist[r.id] = last
                continue
            dist[r.id] = (frozen_array(cat, copy=False), frozen_array(lab, copy=False))
            self._dist_steps.setdefault(r.id, []).append(s)
            self._dist_values.setdefault(r.id, []).append(dist[r.id])
        self._last_dist = dist
        prev = self._steps[-1] if self._steps else None
        edges = prev.edges if prev is not None and prev.edges == now.region_edges else now.region_edges
        names = (now.categories, now.labels)
        if prev is not None and prev.names == names:
            names = prev.names
        poses, m = now.poses, len(self._poses)
        moved = np.abs(poses[:m] - self._poses) if m else np.zeros((0, 3))
        dtheta = np.abs((moved[:, 2] + np.pi) % (2 * np.pi) - np.pi) if m else np.zeros(0)
        keep = m > 0 and len(poses) >= m and float(np.hypot(moved[:, 0], moved[:, 1]).max()) <= HISTORY_POSE_TOLERANCE[0] \
            and float(dtheta.max()) <= HISTORY_POSE_TOLERANCE[1]
        if keep:
            stored = frozen_array(poses[m:])
            self._poses = np.vstack([self._poses, stored])
        else:
            stored = frozen_array(poses)
            self._poses = np.array(poses)
            self._keyframe = s
        self._steps.append(_HistoryStep(
            particle=now.id, weight=now.weight, log_weight=now.log_weight, changed=frozen_array(changed),
            values=frozen_array(region_of[changed]), edges=edges, keyframe=self._keyframe, poses=stored,
            counters=(now.edges_tried, now.edges_accepted, now.merges), names=names, regions=len(now.regions),
        ))  # fmt: skip

    def view(self) -> MapHistory:
        """The steps recorded so far, as a snapshot holds them."""
        return MapHistory(count=len(self._steps), _recorder=self)

    def nbytes(self, count: int) -> int:
        """Bytes of array data held for the first ``count`` steps (distributions counted once, checkpoints too)."""
        steps = self._steps[:count]
        total = sum(st.changed.nbytes + st.values.nbytes + st.poses.nbytes for st in steps)
        total += sum(c.nbytes for c in self._checkpoints[: (count + HISTORY_CHECKPOINT - 1) // HISTORY_CHECKPOINT])
        for r, at in self._dist_steps.items():
            k = bisect.bisect_left(at, count)
            total += sum(c.nbytes + lab.nbytes for c, lab in self._dist_values[r][:k])
        return total

    def particle(self, step: int) -> ParticleSnapshot:
        """The ML particle as it was at step ``step`` (0-based: after node ``step``)."""
        st = self._steps[step]
        base = step - step % HISTORY_CHECKPOINT
        region_of = np.array(self._checkpoints[base // HISTORY_CHECKPOINT])
        for k in range(base + 1, step + 1):
            d = self._steps[k]
            if len(d.changed) and d.changed[-1] >= len(region_of):  # ascending: the last is the newest node
                region_of = np.concatenate([region_of, np.full(int(d.changed[-1]) + 1 - len(region_of), -1, np.int32)])
            region_of[d.changed] = d.values
        poses = np.vstack([self._steps[st.keyframe].poses, *(self._steps[k].poses for k in range(st.keyframe + 1, step + 1))])
        members: dict[int, list[int]] = {}
        for i, r in enumerate(region_of.tolist()):
            members.setdefault(r, []).append(i)
        regions = []
        for r in sorted(members):
            k = bisect.bisect_right(self._dist_steps[r], step) - 1
            cat, lab = self._dist_values[r][k]
            regions.append(RegionSnapshot(id=r, nodes=tuple(members[r]), category=cat, labels=lab))
        ro = tuple(region_of.tolist())
        return ParticleSnapshot(
            id=st.particle, weight=st.weight, log_weight=st.log_weight, poses=frozen_array(poses), region_of=ro,
            regions=tuple(regions), region_edges=st.edges, categories=st.names[0], labels=st.names[1],
            edges_tried=st.counters[0], edges_accepted=st.counters[1], merges=st.counters[2],
            signature=topology_signature(ro, st.edges),
        )  # fmt: skip


@dataclass(frozen=True, eq=False)
class MapHistory:
    """What the filter believed after each of the first ``count`` nodes: the ML particle of that time, its regions,
    their distributions, region edges and poses (within :data:`HISTORY_POSE_TOLERANCE`), rebuilt on demand."""

    count: int
    _recorder: HistoryRecorder = field(repr=False)

    def at(self, nodes: int) -> ParticleSnapshot:
        """The ML particle right after node ``nodes - 1`` was added (``1 <= nodes <= count``), before the events
        that followed it; ValueError outside that range."""
        if not 1 <= nodes <= self.count:
            raise ValueError(f"history: nodes must be in 1..{self.count}, not {nodes}")
        return self._recorder.particle(nodes - 1)

    def region_counts(self) -> tuple[int, ...]:
        """The ML particle's number of regions after each node, without rebuilding any step."""
        return tuple(st.regions for st in self._recorder._steps[: self.count])  # noqa: SLF001 (its own recorder)

    def nbytes(self) -> int:
        """Bytes of array data this history holds."""
        return self._recorder.nbytes(self.count)

    def keyframes(self) -> int:
        """How many of the steps hold every pose (the others hold their new node's)."""
        steps = self._recorder._steps[: self.count]  # noqa: SLF001 (its own recorder)
        return sum(1 for k, st in enumerate(steps) if st.keyframe == k)
