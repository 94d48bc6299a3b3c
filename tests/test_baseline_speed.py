"""The pairing of benchmarks.mapping.baseline_speed: the candidate, an older commit's code and the current defaults,
the run order swapped every round, each round's ratios of its own runs."""

from __future__ import annotations

import pytest

from benchmarks.mapping.baseline_speed import ARMS, BASELINE, CANDIDATE, DEFAULTS, ratio_summary, round_rows
from benchmarks.mapping.paired_speed import schedule, summarise


def test_the_order_is_reversed_every_other_round() -> None:
    order = [name for _, name in schedule(list(ARMS), 3, swap=True)]
    assert order == [CANDIDATE, BASELINE, DEFAULTS, DEFAULTS, BASELINE, CANDIDATE, CANDIDATE, BASELINE, DEFAULTS]
    assert [name for _, name in schedule(["a", "b"], 2)] == ["a", "b", "a", "b"]  # without swap: as before


def _runs() -> list[dict[str, object]]:
    # the load drifts: round 1 is three times slower for every arm; round 2 lost its baseline run
    values = [(60.0, 40.0, 30.0), (150.0, 120.0, 100.0), (70.0, None, 35.0)]
    return [{"round": r, "arm": arm, "cpu_ms_per_node": v, "uptime": f"load {r}"}
            for r, row in enumerate(values) for arm, v in zip(ARMS, row) if v is not None]


def test_ratios_pair_each_round_with_its_own_baseline_run() -> None:
    s = summarise(_runs(), "cpu_ms_per_node", base_arm=BASELINE)
    assert s[CANDIDATE]["ratios"] == [1.5, 1.25]  # round 2 has no baseline run: no ratio
    assert s[CANDIDATE]["ratio_median"] == pytest.approx(1.375)
    assert s[BASELINE]["ratios"] == [1.0, 1.0]
    assert summarise(_runs(), "cpu_ms_per_node")[CANDIDATE]["ratios"] == [2.0, 1.5, 2.0]  # against defaults


def test_round_rows_and_ratio_summary() -> None:
    rows = round_rows(_runs())
    assert [r["round"] for r in rows] == [0, 1, 2] and rows[1]["uptime"] == "load 1"
    assert rows[0]["candidate/baseline"] == 1.5 and rows[0]["baseline/defaults"] == pytest.approx(1.333)
    assert rows[2]["candidate/baseline"] is None and rows[2]["candidate/defaults"] == 2.0
    summary = ratio_summary(_runs())
    assert summary["candidate/defaults"]["ratio_median"] == 2.0
    assert (summary["candidate/baseline"]["ratio_min"], summary["candidate/baseline"]["ratio_max"]) == (1.25, 1.5)
    assert summary["baseline/defaults"]["ratios"] == [1.333, 1.2]
