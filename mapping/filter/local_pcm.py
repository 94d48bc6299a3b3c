"""PCM over short chain stretches only (``closures.pcm_pair_nodes``): the laser chain is trusted where it is
precise, over a few metres, and not across a loop.

:class:`~mapping.filter.closure_verification.ClosureVerifier` compares every pair of a particle's closures and
first refuses each closure whose own cycle with the chain between its two nodes is inconsistent. On a laser
chain that is precise over a few metres but whose heading has slipped by 20° over tens of metres (MIT CSAIL nodes
260-295, Intel 500-550), that own check refuses *right* closures after a slipped stretch, and the pairs of two
closures of different revisits compare the chain over whole loops. :class:`LocalClosureVerifier` keeps PCM's
cycle (Mangelson et al. 2018, eq. 4 as :func:`~mapping.filter.closure_verification.cycle_chi2`) and its
maximum clique, and changes which cycles are tested:

* a closure is checked against the chain alone only when its two nodes are at most ``span`` nodes apart (a short
  loop, where the chain is precise); after a longer walk it is refuted only by a disagreeing neighbour;
* two closures, each taken from its older node to its newer, are compared only when their ends lie within ``span`` nodes of each other on *both* sides, so the
  cycle runs over two short chain stretches; a pair farther apart is not evidence either way and counts as
  consistent in the clique (two closures of different revisits never refute each other).

A wrong closure of a long loop (a look-alike room or corridor cell) is then refuted when another closure of the
same revisit disagrees with it, as the closure audit found (benchmarks/results/notes/issue18-loops.md,
Session 16); a revisit with a single closure keeps it. Deviation from PCM: with the sparse consistency graph, one
closure against one is a tie the clique breaks by arrival order, and the audit found the older one is as often
the look-alike (MIT CSAIL s1 102-166 against the right 103-171; Intel s1 35-249 against 27-237), so a kept
closure contradicted by a refuted one of its revisit stays only when another closure of the revisit (ends within
``span``, another node pair; consistent, since both are in the clique) agrees with it.
"""

from __future__ import annotations

from dataclasses import dataclass

from mapping.filter.closure_verification import Closure, ClosureVerifier, invert_with_covariance


def forward(c: Closure) -> Closure:
    """``c`` from its older node to its newer (a match may have its reference node later than its current one)."""
    if c.a <= c.b:
        return c
    z, cov = invert_with_covariance(c.measurement, c.covariance)
    return Closure(c.b, c.a, z, cov)


@dataclass
class LocalClosureVerifier(ClosureVerifier):
    """:class:`ClosureVerifier` whose cycles use only chain stretches of at most ``span`` nodes."""

    span: int = 20

    def near(self, c1: Closure, c2: Closure) -> bool:
        """Both ends of the two closures within ``span`` nodes along the chain (the cycle's two chain stretches)."""
        c1, c2 = forward(c1), forward(c2)
        return abs(c1.a - c2.a) <= self.span and abs(c1.b - c2.b) <= self.span

    def consistent(self, c1: Closure, c2: Closure) -> bool:
        c1, c2 = forward(c1), forward(c2)  # so the cycle's chain pieces join the older ends and the newer ends
        return not self.near(c1, c2) or super().consistent(c1, c2)

    def plausible(self, c: Closure) -> bool:
        return abs(c.a - c.b) > self.span or super().plausible(c)

    def refuted(self, closures: list[Closure]) -> list[int]:
        """PCM's refuted closures (:meth:`ClosureVerifier.refuted` with the gated tests), and also every kept closure
        that a refuted one of the same revisit contradicts while no other closure of that revisit (another node
        pair, ends within ``span``) agrees with it: one closure against one is a tie the clique breaks by arrival
        order only, so a contested closure needs a second one to stay (the first of a look-alike and the right
        revisit then both go, and the next closure of the revisit decides)."""
        bad = set(super().refuted(closures))
        rivals = [closures[j] for j in bad if self.plausible(closures[j])]  # outside the clique, not by their own cycle
        kept = [i for i in range(len(closures)) if i not in bad]
        contested = []
        for i in kept:
            c = closures[i]
            if not any(self.near(c, r) and not self.consistent(c, r) for r in rivals):
                continue
            pair = {c.a, c.b}
            if not any({closures[k].a, closures[k].b} != pair and self.near(c, closures[k]) for k in kept if k != i):
                contested.append(i)
        return sorted(bad | set(contested))
