"""The revisited place's scan likelihood in the weight (``weights.revisit_closures``, off; beyond the paper's
per-node map rule, issue 18 item 4).

ICRA 2014 §IV-D weighs each particle as Walter et al. (2013): w_t = p(z_t | G_t, X_t, z^{t-1}) w_{t-1}, the new
scan under the particle's map (:mod:`mapping.filter.weights`). The map there is the scans of the nearest earlier
nodes (``weights.map_nodes`` within ``map_radius``, not the ``exclude_recent`` newest), and at a revisit these are
mostly the same pass's nodes a few steps back: they explain the new scan equally well in a particle that closed the
loop and in one that did not, so the closers gain nothing and ambiguous closures held by a few particles are lost
to the resampling's draw.

With the option, after every particle's step 4 for a node (and after the finish round), each distinct closure
(a, b), a < b, that some particle accepted in that step and that spans at least ``weights.revisit_min_gap`` nodes
adds to **every** particle's log-weight the tempered likelihood of node b's scan against the scans of the revisited
place — the nodes a − h … a + h (h = ``map_nodes`` // 2, none within ``revisit_min_gap`` of b) — placed at that
particle's own estimates (:func:`revisit_log_likelihood`, the same endpoint model and tempering as step 4). A
particle whose graph holds a consistent closure places b on the earlier pass and scores it high; one that did not
close the loop sees the old place misplaced (or not near at all) and scores ~0 (the ratio against an unmapped
place); one whose graph could not hold the closure it accepted (its residual spread the error) sees b beside the
place and scores in between. The same node sets are scored in every particle, so the term compares only where each
particle puts them.

Deviations from the paper's weight (also in docs/semantic-graph.md, "The revisited place in the weight"):
* a scan other than z_t may be scored (the closure's later node b, which the finish round or a region's own round
  can pair long after it arrived), and it is scored again though step 4 already weighed it once: the term is
  evidence that the particles' maps disagree on, not a second sample of z_b;
* the map is the revisited place's nodes by their index around a (the closure says which place), not the nodes
  nearest b in each particle's estimate.
The consistency test's verdict enters the weight as before (``closures.refuted_log_weight`` per closure PCM
refutes): this module adds no χ² term (a closure-set χ² term scored the right particle worst on FR079 s2: benchmarks/results/notes/issue18-loops.md).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from mapping.config import WeightConfig
from mapping.filter.weights import scan_log_likelihood
from mapping.geometry import transform_points
from mapping.trace import RevisitWeighted, Trace

if TYPE_CHECKING:
    from mapping.filter.node_store import NodeStore
    from mapping.filter.particle import Particle

FloatArray = NDArray[np.float64]


def revisited_place(a: int, b: int, *, config: WeightConfig) -> NDArray[np.intp]:
    """The nodes of the place closure (a, b), a < b, revisits: a − h … a + h (h = ``map_nodes`` // 2), none within
    ``revisit_min_gap`` nodes of b; empty when the closure spans fewer than ``revisit_min_gap`` nodes."""
    if b - a < config.revisit_min_gap:
        return np.zeros(0, dtype=np.intp)
    h = config.map_nodes // 2
    return np.arange(max(0, a - h), min(a + h, b - config.revisit_min_gap) + 1, dtype=np.intp)


def revisit_log_likelihood(est: FloatArray, a: int, b: int, *, store: NodeStore, config: WeightConfig) -> float:
    """Tempered log p(z_b | the revisited place's scans at ``est``) for closure (a, b), a < b (ratio against an
    unmapped place, :func:`mapping.filter.weights.scan_log_likelihood`); 0 for a closure too short to count."""
    place = revisited_place(a, b, config=config)
    if place.size == 0:
        return 0.0
    nodes = store.nodes
    world = np.vstack([transform_points(est[n], nodes[n].points) for n in place])
    return scan_log_likelihood(nodes[b].points, est[b], world, config=config)


def distinct_closures(pairs: Iterable[tuple[int, int]]) -> list[tuple[int, int]]:
    """The distinct node pairs (earlier, later) of ``pairs``, in first-seen order."""
    out: dict[tuple[int, int], None] = {}
    for i, j in pairs:
        out.setdefault((min(i, j), max(i, j)), None)
    return list(out)


def weigh_revisits(
    particles: Sequence[Particle], pairs: Iterable[tuple[int, int]], *, store: NodeStore, config: WeightConfig,
    trace: Trace,
) -> None:
    """Add each distinct long closure's revisit likelihood (:func:`revisit_log_likelihood`) to every particle's
    log-weight and cumulative weight; each term is reported (:class:`~mapping.trace.RevisitWeighted`)."""
    for a, b in distinct_closures(pairs):
        if b - a < config.revisit_min_gap:
            continue
        for p in particles:
            ll = revisit_log_likelihood(p.est, a, b, store=store, config=config)
            p.log_weight += ll
            p.cumulative += ll
            if trace:
                trace.emit(RevisitWeighted(particle=p.id, ref_node=a, cur_node=b, log_likelihood=float(ll)))
