"""benchmarks.mapping.varied_lobo: each building's value is chosen on the other buildings only (a value with a
negative gain on a fit tour is not admissible, then the most Fig. 8 hits), and the held-out figures are that
building's at the chosen value."""

from __future__ import annotations

import pytest

from benchmarks.mapping.varied_lobo import lobo


def _row(dense: float, hits: int, gain_tv: float = 1.0) -> dict:
    return {"semantic_language_dense": dense, "language_gain_dense": 5.0, "language_gain_third_visited": gain_tv,
            "fig8_dense": {"named_first": hits, "mapped": 2}}


def test_value_chosen_on_the_other_buildings() -> None:
    # value "a": best on A and C, but a negative third_visited gain on B; value "b": fewer hits everywhere but B
    a = {("A", 0): _row(0.9, 2), ("B", 0): _row(0.5, 2, gain_tv=-0.1), ("C", 0): _row(0.8, 2)}
    b = {("A", 0): _row(0.6, 1), ("B", 0): _row(0.7, 1), ("C", 0): _row(0.6, 1)}
    res = lobo([("a", a), ("b", b)])
    # holding out B, "a" is admissible on A + C and wins; holding out A or C, B's negative gain rules "a" out
    assert {k: v["value"] for k, v in res["buildings"].items()} == {"A": "b", "B": "a", "C": "b"}
    assert res["buildings"]["B"]["dense"] == pytest.approx(50.0)
    assert res["held_out"]["fig8_hits"] == 1 + 2 + 1
    assert res["negative_tours"] == ["B/0 third_visited"]
