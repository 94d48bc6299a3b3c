"""Closures refused early come back (``closures.readmit_revisit_nodes``): the consistent set is chosen per revisit
as the maximum clique over every candidate seen so far, not decided once at each closure's arrival.

:meth:`~mapping.filter.closure_verification.ClosureVerifier.refuted` runs over the closures a particle's pose graph
holds; a closure it refutes leaves the graph and is never tested again. Each closure is therefore judged against
the closures that happened to arrive before it: the first closure of a revisit wins every one-against-one vote, and
when it is a look-alike (MIT CSAIL s1 102-166, Intel s1 35-249) the right closures that follow are refused one per
round (benchmarks/results/notes/issue18-loops.md, Session 16, pairpcm). Kimera-RPGO (MIT-SPARK) keeps every loop
closure it was given and recomputes the maximum clique of the consistency graph when a new one arrives, so a
closure outside yesterday's clique re-enters when later ones agree with it. Here:

* the candidates are the pose graph's closures and the ones PCM took out before (a particle's ``withheld``);
* they are grouped by revisit (:func:`revisit_groups`): two closures, each from its older node to its newer, are
  of one revisit when both ends lie within ``span`` nodes of each other (the same stretch of current nodes meeting
  the same stretch of old ones); a group is a connected component of that relation;
* in each group the closures that pass the verifier's own check
  (:meth:`~mapping.filter.closure_verification.ClosureVerifier.plausible`) form the consistency graph
  (:meth:`~mapping.filter.closure_verification.ClosureVerifier.consistent`, PCM's cycle, Mangelson et al. 2018
  eq. 4) and its *maximum* cliques are found exactly (Bron-Kerbosch with pivoting; a group holds a few dozen
  closures at most), not greedily;
* the closures in every maximum clique of their group are kept (:func:`readmitted`); the others wait;
* with ``closures.readmit_quorum`` Q > 1, a revisit after a long loop (a closure whose two nodes are more than
  ``span`` apart) enters the graph only once Q of its closures agree: until then the particle's estimate is not
  bent by the first look-alike pair (MIT CSAIL s1 102-166 and 100-168 agree with each other), so the scan matches
  of the revisit's next proposals start from an unbent guess.

Deviations from PCM / Kimera-RPGO, and why (docs/semantic-graph.md, "Closure verification"):

* Per revisit, not over all closures: two closures of different revisits close a cycle over a whole loop of the
  chain, which the laser chain cannot decide (it drifts 20-50° over a building, intelverify), so they never refute
  each other.
* A tie is nobody's: when a group has several maximum cliques only the closures common to all are kept (one
  look-alike against one right closure: neither, until a third closure of the revisit agrees with one of them).
  PCM's clique solver breaks the tie by vertex order, which is arrival order — the first-come vote again.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from mapping.filter.closure_verification import Closure, ClosureVerifier


def same_revisit(c1: Closure, c2: Closure, span: int) -> bool:
    """Both closures, each from its older node to its newer, have both ends within ``span`` nodes of each other."""
    return abs(min(c1.a, c1.b) - min(c2.a, c2.b)) <= span and abs(max(c1.a, c1.b) - max(c2.a, c2.b)) <= span


def revisit_groups(closures: Sequence[Closure], span: int) -> list[list[int]]:
    """Indices of ``closures`` in connected components of :func:`same_revisit`, each ascending, by first index."""
    if not closures:
        return []
    ends = np.array([(min(c.a, c.b), max(c.a, c.b)) for c in closures])
    near = (np.abs(ends[:, None, :] - ends[None, :, :]) <= span).all(axis=2)
    _, label = connected_components(csr_matrix(near), directed=False)
    groups: dict[int, list[int]] = {}
    for i, g in enumerate(label.tolist()):
        groups.setdefault(g, []).append(i)
    return sorted(groups.values(), key=lambda g: g[0])


def maximum_cliques(adjacency: NDArray[np.bool_]) -> list[list[int]]:
    """Every maximum clique of the symmetric boolean ``adjacency`` (diagonal ignored), exactly, by Bron-Kerbosch
    with pivoting over the maximal cliques. Each sorted; none for an empty graph."""
    n = len(adjacency)
    nbr = [set(np.flatnonzero(adjacency[i]).tolist()) - {i} for i in range(n)]
    best: list[list[int]] = []
    size = 0

    def expand(r: list[int], p: set[int], x: set[int]) -> None:
        nonlocal best, size
        if len(r) + len(p) < size:
            return  # cannot reach the largest clique found so far
        if not p:
            if not x:
                if len(r) > size:
                    best, size = [sorted(r)], len(r)
                elif len(r) == size:
                    best.append(sorted(r))
            return
        pivot = max(p | x, key=lambda u: len(nbr[u] & p))
        for v in sorted(p - nbr[pivot]):
            expand(r + [v], p & nbr[v], x & nbr[v])
            p = p - {v}
            x = x | {v}

    if n:
        expand([], set(range(n)), set())
    return best


class RevisitChoice(NamedTuple):
    """The closures kept, and those that agree but wait for their revisit's quorum (ascending indices)."""

    kept: list[int]
    waiting: list[int]


def revisit_choice(verifier: ClosureVerifier, closures: Sequence[Closure], span: int, quorum: int = 1) -> RevisitChoice:
    """Per revisit group (:func:`revisit_groups`), the plausible closures common to every maximum clique of the
    group's consistency graph: kept when they are at least ``quorum`` or every closure of the group is a short loop
    (its two nodes at most ``span`` apart, where the chain decides), else waiting."""
    keep: list[int] = []
    wait: list[int] = []
    for group in revisit_groups(closures, span):
        ok = [i for i in group if verifier.plausible(closures[i])]
        m = np.eye(len(ok), dtype=bool)
        for u in range(len(ok)):
            for v in range(u + 1, len(ok)):
                m[u, v] = m[v, u] = verifier.consistent(closures[ok[u]], closures[ok[v]])
        cliques = maximum_cliques(m)
        if cliques:
            common = [ok[u] for u in set(cliques[0]).intersection(*cliques[1:])]
            short = all(abs(closures[i].a - closures[i].b) <= span for i in group)
            (keep if len(common) >= quorum or short else wait).extend(common)
    return RevisitChoice(sorted(keep), sorted(wait))


def readmitted(verifier: ClosureVerifier, closures: Sequence[Closure], span: int, quorum: int = 1) -> list[int]:
    """Indices of ``closures`` kept, ascending (:func:`revisit_choice`)."""
    return revisit_choice(verifier, closures, span, quorum).kept
