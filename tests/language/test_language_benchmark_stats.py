"""The paired bootstrap that benchmarks/language/grounding.py reports its intervals with."""

from __future__ import annotations

import importlib

import pytest


def _bench():  # type: ignore[no-untyped-def]
    return importlib.import_module("benchmarks.language.grounding")


def _result(with_: dict[str, dict[str, float]], without: dict[str, dict[str, float]], cases: list[tuple[str, bool]]) -> dict:
    def column(d: dict[str, dict[str, float]]) -> dict:
        return {c: {"mean": 0.0, "tours": len(v), "per_tour": v} for c, v in d.items()}

    return {"seeds": sorted({int(t) for v in with_.values() for t in v}),
            "semantic_accuracy": {"with": column(with_), "without": column(without)},
            "fig8_cases": [{"tour": f"tour{t}", "mapped": True, "named_first": ok} for t, ok in cases]
                          + [{"tour": "tour0", "mapped": False, "named_first": False}]}


def test_bootstrap_is_paired_over_tours() -> None:
    boot = _bench().bootstrap
    # the same gain of 0.1 on every tour, whatever the tours' levels: the interval is that one value
    same = _result({"lab": {"0": 0.9, "1": 0.3}}, {"lab": {"0": 0.8, "1": 0.2}}, [("0", True), ("1", True)])
    ci = boot(same)
    assert ci["mean_gain_over_categories"] == pytest.approx([0.1, 0.1])
    assert ci["fig8_fraction_named_first_of_mapped"] == [1.0, 1.0]
    # gains 0 and 0.2 on two tours, Fig. 8 right on one of them: the interval spans both ends
    apart = _result({"lab": {"0": 0.5, "1": 0.7}}, {"lab": {"0": 0.5, "1": 0.5}}, [("0", False), ("1", True)])
    ci = boot(apart)
    assert ci["mean_gain_over_categories"] == pytest.approx([0.0, 0.2])
    assert ci["fig8_fraction_named_first_of_mapped"] == [0.0, 1.0]
    # a column without per-tour values (an old --without-from file): no interval
    del apart["semantic_accuracy"]["without"]["lab"]["per_tour"]
    assert boot(apart) is None


def test_pool_joins_disjoint_tours_and_refuses_overlaps() -> None:
    bench = _bench()
    a = _result({"lab": {"0": 0.9}}, {"lab": {"0": 0.8}}, [("0", True)]) | {"language_overrides": {}}
    b = _result({"lab": {"1": 0.5}, "office": {"1": 0.6}}, {"lab": {"1": 0.2}, "office": {"1": 0.6}},
                [("1", False)]) | {"language_overrides": {}}
    p = bench.pool([a, b])
    assert p["seeds"] == [0, 1]
    assert p["semantic_accuracy"]["with"]["lab"]["mean"] == pytest.approx(0.7)
    assert p["semantic_accuracy"]["mean_gain_over_categories"] == pytest.approx((0.2 + 0.0) / 2)
    assert (p["fig8_mapped"], p["fig8_named_first_of_mapped"]) == (2, 1)
    with pytest.raises(SystemExit, match="disjoint seeds"):
        bench.pool([a, a])


def test_compare_is_the_paired_change() -> None:
    bench = _bench()
    base = _result({"lab": {"0": 0.5, "1": 0.6}}, {"lab": {"0": 0.4, "1": 0.2}}, [("0", False), ("1", True)])
    # the same tours, every tour 0.05 better with the option and one more Fig. 8 case right
    other = _result({"lab": {"0": 0.55, "1": 0.65}}, {"lab": {"0": 0.4, "1": 0.2}}, [("0", True), ("1", True)])
    d = bench.compare(base, other)
    assert d["mean_gain_change"] == pytest.approx(0.05)
    assert d["mean_gain_change_ci95"] == pytest.approx([0.05, 0.05])  # tour spread cancels
    assert d["fig8_named_first_change"] == 1 and d["fig8_named_first_change_ci95"] == [0.0, 2.0]
    with pytest.raises(SystemExit, match="other seeds"):
        bench.compare(base, _result({"lab": {"5": 0.5}}, {"lab": {"5": 0.5}}, []))


def test_pool_keeps_the_semantics_overrides_and_refuses_mixed_ones() -> None:
    bench = _bench()
    sem = {"appearance_region_correlation": 0.25}
    a = _result({"lab": {"0": 0.9}}, {"lab": {"0": 0.8}}, [("0", True)]) | {"language_overrides": {},
                                                                           "semantics_overrides": sem, "commit": "abc"}
    b = _result({"lab": {"1": 0.5}}, {"lab": {"1": 0.2}}, [("1", False)]) | {"language_overrides": {},
                                                                            "semantics_overrides": sem, "commit": "abc"}
    p = bench.pool([a, b])
    assert p["semantics_overrides"] == sem and p["mapped_at"] == ["abc", "abc"]
    with pytest.raises(SystemExit, match="one configuration"):
        bench.pool([a, b | {"semantics_overrides": {}}])
