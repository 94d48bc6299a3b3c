"""The remaining-error decomposition (benchmarks/mapping/remaining_error.py) on a generated loop: the true revisit
pairs are the second lap's, and re-solving a drifted chain with true closures brings it back to the truth while a
look-alike closure bends it."""

from __future__ import annotations

import numpy as np

from benchmarks.mapping.remaining_error import revisit_pairs, solve
from mapping.geometry import between, compose


def _loop(n: int = 120) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 5 m circle driven twice (truth), its chain with a heading bias of 0.01 rad per step, and stamps 1 s apart."""
    s = np.linspace(0.0, 4.0 * np.pi, n, endpoint=False)
    truth = np.stack([5.0 * np.cos(s), 5.0 * np.sin(s), s + np.pi / 2], axis=1)
    steps = between(truth[:-1], truth[1:]) + np.array([0.0, 0.0, 0.01])
    chain = [truth[0]]
    for d in steps:
        chain.append(compose(chain[-1], d))
    return np.arange(n, dtype=float), truth, np.array(chain)


def test_revisit_pairs_are_the_second_lap() -> None:
    t, truth, _ = _loop()
    pairs = revisit_pairs(t, truth)
    assert [b for _, b in pairs] == list(range(59, 120))  # every second-lap node (59 lies 0.26 m from node 0)
    assert all(abs(b - a - 60) <= 1 for a, b in pairs)  # paired with itself a lap earlier


def test_true_closures_straighten_the_chain_and_a_look_alike_does_not() -> None:
    t, truth, chain = _loop()
    far = lambda poses: float(np.hypot(*(poses[-1, :2] - truth[-1, :2])))  # noqa: E731
    assert far(chain) > 2.0
    closures = [(a, b, between(truth[a], truth[b])) for a, b in revisit_pairs(t, truth)]
    assert far(solve(chain, closures)) < 0.3
    look_alike = [(a, b, compose(between(truth[a], truth[b]), np.array([3.0, 0.0, 0.0]))) for a, b, _ in closures]
    assert far(solve(chain, look_alike)) > 1.0
