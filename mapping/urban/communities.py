"""Semantic communities of the frame graph (Urban-paper §3.2, eq. 2): Leiden or Louvain, seeded.

Both algorithms maximise modularity with resolution γ (eq. 2; Reichardt-Bornholdt's configuration
Hamiltonian, paper ref. [39]). Implementations: igraph's ``community_leiden(objective_function=
"modularity")`` and ``community_multilevel`` (Louvain), or leidenalg's ``RBConfigurationVertexPartition``
(Leiden only: its Louvain mode crashes, see :func:`partition_once`). Each run is seeded; the kept partition is the one
of highest modularity over ``n_seeds`` seeds, as the paper keeps the maximum-modularity configuration.

Beyond the paper: each frame's *confidence* is the share of seed runs that put it in its kept
community (runs aligned to the kept one by Hungarian matching of their overlap), and γ can be chosen
by a sweep over a log-spaced grid: of the partitions found at each γ, the one of maximum plain
modularity, as the paper keeps "maximum modularity"; ties go to the partition that persists over the
widest range of γ (ref. [39] reads significant structure as what persists as γ varies), see
:func:`choose_resolution`.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import igraph as ig
import numpy as np
from scipy.optimize import linear_sum_assignment

Algorithm = Literal["leiden", "louvain"]
Implementation = Literal["igraph", "leidenalg"]
Cancel = Callable[[], bool]


class Cancelled(Exception):
    """Raised when a ``should_cancel`` hook returned True."""


def _relabel(membership: Sequence[int]) -> np.ndarray:
    """Communities numbered 0.. in order of first appearance along the route (stable output)."""
    m = np.asarray(membership, np.int64)
    _, first, inv = np.unique(m, return_index=True, return_inverse=True)
    rank = np.argsort(np.argsort(first))
    return rank[inv]


def check_supported(algorithm: Algorithm, implementation: Implementation) -> None:
    """Louvain would be leidenalg's optimiser with refinement off, but leidenalg 0.12 segfaults with
    ``Optimiser.refine_partition = False`` (measured here), so Louvain runs with igraph only."""
    if algorithm == "louvain" and implementation == "leidenalg":
        raise ValueError("louvain runs with implementation='igraph' (leidenalg has no working Louvain mode)")


def partition_once(
    g: ig.Graph, *, algorithm: Algorithm, implementation: Implementation, resolution: float, seed: int
) -> np.ndarray:
    """One seeded run; returns membership (N,) numbered in route order."""
    if implementation == "igraph":
        # igraph draws from the RNG installed with set_random_number_generator (Python's `random` by
        # default): a private seeded Random keeps runs reproducible without touching global state.
        ig.set_random_number_generator(random.Random(seed))
        try:
            if algorithm == "leiden":
                cl = g.community_leiden(
                    objective_function="modularity", weights="weight", resolution=resolution, n_iterations=-1
                )
            else:
                cl = g.community_multilevel(weights="weight", resolution=resolution)
        finally:
            ig.set_random_number_generator(random)
        return _relabel(cl.membership)
    check_supported(algorithm, implementation)
    import leidenalg as la

    part = la.RBConfigurationVertexPartition(g, weights="weight", resolution_parameter=resolution)
    opt = la.Optimiser()
    opt.set_rng_seed(seed)
    opt.optimise_partition(part, n_iterations=-1)
    return _relabel(part.membership)


def modularity(g: ig.Graph, membership: np.ndarray, *, resolution: float = 1.0) -> float:
    """Newman's weighted modularity Q at resolution γ (eq. 2 normalised by 2m)."""
    return float(g.modularity(membership.tolist(), weights="weight", resolution=resolution, directed=False))


def align(reference: np.ndarray, other: np.ndarray) -> np.ndarray:
    """``other`` relabelled onto ``reference`` by maximum-overlap one-to-one matching; unmatched -> -1."""
    nr, no = int(reference.max()) + 1, int(other.max()) + 1
    overlap = np.zeros((no, nr), np.int64)
    np.add.at(overlap, (other, reference), 1)
    ro, rr = linear_sum_assignment(-overlap)
    mapping = np.full(no, -1, np.int64)
    mapping[ro] = rr
    return mapping[other]


@dataclass
class Partition:
    """The kept partition, its modularity at γ, per-frame confidence and every seed's run."""

    membership: np.ndarray
    modularity: float
    resolution: float
    seed: int
    confidence: np.ndarray
    runs: list[tuple[int, float]] = field(default_factory=list)  # (seed, modularity) of every run

    @property
    def n_communities(self) -> int:
        return int(self.membership.max()) + 1 if self.membership.size else 0

    @property
    def stability(self) -> float:
        return float(self.confidence.mean()) if self.confidence.size else 1.0


def best_partition(
    g: ig.Graph,
    *,
    algorithm: Algorithm,
    implementation: Implementation,
    resolution: float,
    seed: int = 0,
    n_seeds: int = 5,
    should_cancel: Cancel | None = None,
) -> Partition:
    """Max-modularity partition over seeds ``seed .. seed+n_seeds-1`` plus consensus confidence."""
    results: list[tuple[int, float, np.ndarray]] = []
    for s in range(seed, seed + n_seeds):
        if should_cancel is not None and should_cancel():
            raise Cancelled("cancelled during community detection")
        m = partition_once(g, algorithm=algorithm, implementation=implementation, resolution=resolution, seed=s)
        results.append((s, modularity(g, m, resolution=resolution), m))
    best = max(results, key=lambda r: (r[1], -r[0]))
    agree = np.mean([align(best[2], m) == best[2] for _, _, m in results], axis=0)
    return Partition(best[2], best[1], resolution, best[0], agree, [(s, q) for s, q, _ in results])


#: How a γ's partition is made from its seed runs: :func:`best_partition`'s signature.
PartitionRule = Callable[..., Partition]


def sweep_resolution(
    g: ig.Graph,
    *,
    grid: Sequence[float],
    algorithm: Algorithm,
    implementation: Implementation,
    seed: int = 0,
    n_seeds: int = 5,
    should_cancel: Cancel | None = None,
    progress: Callable[[float], None] | None = None,
    same: float = 0.95,
    score_graph: ig.Graph | None = None,
    partition: PartitionRule | None = None,
) -> tuple[Partition, list[Partition]]:
    """Best partition at each γ of ``grid`` (ascending) and the chosen one (:func:`choose_resolution`,
    scored on ``score_graph`` when given, else on ``g``). ``partition`` makes each γ's partition from its seed
    runs (default :func:`best_partition`; a benchmark may pass another rule, e.g. a per-frame consensus)."""
    parts: list[Partition] = []
    grid = sorted(grid)
    rule = partition or best_partition
    for n, gamma in enumerate(grid):
        parts.append(
            rule(
                g, algorithm=algorithm, implementation=implementation, resolution=float(gamma),
                seed=seed, n_seeds=n_seeds, should_cancel=should_cancel,
            )
        )  # fmt: skip
        if progress is not None:
            progress((n + 1) / len(grid))
    return choose_resolution(parts, g=g if score_graph is None else score_graph, same=same), parts


def choose_resolution(parts: list[Partition], *, g: ig.Graph, same: float = 0.95, resolution: float = 1.0) -> Partition:
    """The paper's rule (§3.2: "we choose maximum modularity"): the sweep partition of highest plain
    modularity Q (γ = 1) on ``g``, to 3 decimals; ties go to the partition persisting over the widest run
    of γ (adjacent sweep partitions with NMI ≥ ``same``, ref. [39]), then to the γ nearest 1.

    ``g`` may be another graph on the same frames than the one clustered: the pipeline's default passes
    the revisit edges only (:func:`mapping.urban.similarity_graph.revisit_edges`), so that Q measures how
    well a partition explains descriptor similarity beyond route contiguity (docs/urban.md). A graph with
    no edge scores every partition 0 (the tie-breaks decide). ``resolution``: the ρ of the scoring modularity
    (1, the paper's plain Q; a benchmark sweeps it)."""
    run_length: dict[int, int] = {}
    start = 0
    for i in range(1, len(parts) + 1):
        if i == len(parts) or _nmi(parts[i - 1].membership, parts[i].membership) < same:
            for j in range(start, i):
                run_length[j] = i - start
            start = i
    q1 = [modularity(g, p.membership, resolution=resolution) if g.ecount() else 0.0 for p in parts]
    best = max(
        range(len(parts)),
        key=lambda i: (round(q1[i], 3), run_length[i], -abs(np.log(parts[i].resolution))),
    )
    return parts[best]


def _nmi(a: np.ndarray, b: np.ndarray) -> float:
    return float(ig.compare_communities(a.tolist(), b.tolist(), method="nmi"))
