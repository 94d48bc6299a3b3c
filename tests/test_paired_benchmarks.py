"""The pairing arithmetic of the paired benchmarks (benchmarks.mapping.paired_speed / paired_quality /
paired_language): run order, medians, ratios to the same round's defaults, paired differences and gains."""

from __future__ import annotations

import math

import pytest

from benchmarks.mapping.paired_language import set_gain, tour_gain
from benchmarks.mapping.paired_quality import paired
from benchmarks.mapping.paired_speed import CONSEC, DEFAULTS, arms, schedule, summarise


def test_arms_are_defaults_candidate_then_each_option_alone() -> None:
    named = arms(CONSEC, singles=True)
    assert list(named) == [DEFAULTS, "candidate", *CONSEC]
    assert named[DEFAULTS] == [] and named["candidate"] == CONSEC
    assert all(named[s] == [s] for s in CONSEC)
    assert list(arms(CONSEC, singles=False)) == [DEFAULTS, "candidate"]
    assert list(arms(CONSEC[:1], singles=True)) == [DEFAULTS, "candidate"]  # one option: its single is the candidate


def test_schedule_alternates_the_arms_round_by_round() -> None:
    assert schedule(["a", "b"], 3) == [(0, "a"), (0, "b"), (1, "a"), (1, "b"), (2, "a"), (2, "b")]
    assert [name for _, name in schedule(["a", "b", "c"], 2)] == ["a", "b", "c", "a", "b", "c"]


def test_ratio_is_paired_with_the_same_rounds_defaults_not_the_ratio_of_medians() -> None:
    # the machine's load drifts between rounds: round 1 is four times slower for both arms
    runs = [{"round": r, "arm": arm, "ms": v} for r, (d, c) in enumerate([(10, 12), (40, 44), (20, 30)])
            for arm, v in ((DEFAULTS, d), ("candidate", c))]
    s = summarise(runs, "ms")
    assert s[DEFAULTS]["values"] == [10.0, 40.0, 20.0] and s[DEFAULTS]["median"] == 20.0
    assert s["candidate"]["median"] == 30.0  # ratio of medians would say 1.5
    assert s["candidate"]["ratios"] == [1.2, 1.1, 1.5]
    assert s["candidate"]["ratio_median"] == pytest.approx(1.2)
    assert (s["candidate"]["ratio_min"], s["candidate"]["ratio_max"]) == pytest.approx((1.1, 1.5))
    assert s[DEFAULTS]["ratio_median"] == 1.0


def test_a_round_without_its_defaults_run_gives_no_ratio() -> None:
    runs = [{"round": 0, "arm": DEFAULTS, "ms": 10.0}, {"round": 0, "arm": "candidate", "ms": 20.0},
            {"round": 1, "arm": "candidate", "ms": 99.0}]
    s = summarise(runs, "ms")
    assert s["candidate"]["ratios"] == [2.0] and s["candidate"]["median"] == pytest.approx(59.5)
    only = summarise([{"round": 0, "arm": "candidate", "ms": 5.0}], "ms")
    assert only["candidate"]["ratio_median"] is None


def test_paired_difference_counts_lower_topological_error_as_better() -> None:
    rows = [{"defaults": {"jaccard": 0.5, "topological_error": 0.10}, "candidate": {"jaccard": 0.6, "topological_error": 0.0}},
            {"defaults": {"jaccard": 0.7, "topological_error": 0.0}, "candidate": {"jaccard": 0.5, "topological_error": 0.0}},
            {"defaults": {"jaccard": 0.4, "topological_error": 0.0}, "candidate": {"jaccard": 0.4, "topological_error": 0.05}}]
    j = paired(rows, "jaccard")
    assert j["diffs"] == [0.1, -0.2, 0.0] and j["mean"] == pytest.approx(-0.1 / 3)
    assert (j["better"], j["worse"], j["same"]) == (1, 1, 1)
    assert j["se"] == pytest.approx(math.sqrt(((0.1 + 0.1 / 3) ** 2 + (0.2 - 0.1 / 3) ** 2 + (0.1 / 3) ** 2) / 2 / 3))
    assert j["ci95"][0] <= j["mean"] <= j["ci95"][1]
    t = paired(rows, "topological_error")
    assert (t["better"], t["worse"], t["same"]) == (1, 1, 1) and t["min"] == pytest.approx(-0.1)


def test_language_gain_per_tour_and_over_the_set() -> None:
    a = {"without": {"office": 0.5, "lab": 0.2, "_all": 0.4}, "with": {"office": 0.7, "lab": 0.2, "_all": 0.6}}
    b = {"without": {"office": 0.3, "_all": 0.3}, "with": {"office": 0.6, "_all": 0.6}}
    assert tour_gain(a) == pytest.approx(0.1)  # _all is not a category
    rows = [{"d": a}, {"d": b}]
    # per category over the tours: office (0.65 - 0.4), lab (0.2 - 0.2): mean 0.125, not the mean of tour gains 0.2
    assert set_gain(rows, "d") == pytest.approx(0.125)


def test_an_extra_arm_is_mapped_beside_the_candidate_with_its_own_options() -> None:
    named = arms(["nodes.scan_odometry=true"], singles=False,
                 extra=["tol:nodes.scan_odometry=true,nodes.scan_odometry_tolerance=0.001"])
    assert list(named) == [DEFAULTS, "candidate", "tol"]
    assert named["tol"] == ["nodes.scan_odometry=true", "nodes.scan_odometry_tolerance=0.001"]
    assert [name for _, name in schedule(list(named), 2)] == [DEFAULTS, "candidate", "tol"] * 2
    for bad in ("no-colon", "candidate:nodes.spacing=2", "x:"):
        with pytest.raises(SystemExit, match="--arm"):
            arms([], singles=False, extra=[bad])
