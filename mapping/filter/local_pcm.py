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
* two closures are compared only when their ends lie within ``span`` nodes of each other on *both* sides, so the
  cycle runs over two short chain stretches; a pair farther apart is not evidence either way and counts as
  consistent in the clique (two closures of different revisits never refute each other).

A wrong closure of a long loop (a look-alike room or corridor cell) is then refuted when another closure of the
same revisit disagrees with it, as the closure audit found (benchmarks/results/notes/issue18-loops.md,
Session 16); a revisit with a single closure keeps it.
"""

from __future__ import annotations

from dataclasses import dataclass

from mapping.filter.closure_verification import Closure, ClosureVerifier


@dataclass
class LocalClosureVerifier(ClosureVerifier):
    """:class:`ClosureVerifier` whose cycles use only chain stretches of at most ``span`` nodes."""

    span: int = 20

    def near(self, c1: Closure, c2: Closure) -> bool:
        """Both ends of the two closures within ``span`` nodes along the chain (the cycle's two chain stretches)."""
        return abs(c1.a - c2.a) <= self.span and abs(c1.b - c2.b) <= self.span

    def consistent(self, c1: Closure, c2: Closure) -> bool:
        return not self.near(c1, c2) or super().consistent(c1, c2)

    def plausible(self, c: Closure) -> bool:
        return abs(c.a - c.b) > self.span or super().plausible(c)
