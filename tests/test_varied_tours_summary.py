"""benchmarks.mapping.varied_tours' summary: worst building by the metric's direction, paired Δ to baseline, tours
without a language run left out of the language figures (not counted as zero)."""

from __future__ import annotations

import pytest

from benchmarks.mapping.varied_tours import METRICS, summarise


def _row(variant: str, building: str, seed: int, jaccard: float, topo: float, lang: float | None) -> dict:
    row = {m: 0.5 for m in METRICS} | {"variant": variant, "building": building, "seed": seed,
                                       "jaccard": jaccard, "topological_error": topo}
    row["semantic_language"] = lang
    row["language_gain"] = None if lang is None else 100 * (lang - 0.5)
    return row


def test_worst_building_paired_delta_and_missing_language() -> None:
    rows = [
        _row("baseline", "A", 0, 0.8, 0.00, 0.7), _row("baseline", "B", 0, 0.6, 0.02, 0.6),
        _row("baseline", "A", 1, 0.7, 0.00, None), _row("baseline", "B", 1, 0.5, 0.04, None),
        _row("fov360", "A", 0, 0.4, 0.10, 0.5), _row("fov360", "B", 0, 0.6, 0.00, 0.6),
        _row("fov360", "A", 1, 0.3, 0.06, None), _row("fov360", "B", 1, 0.5, 0.00, None),
    ]
    s = summarise(rows)
    j = s["fov360"]["jaccard"]
    assert j["mean"] == pytest.approx(0.45)
    assert j["per_seed"] == {"0": pytest.approx(0.5), "1": pytest.approx(0.4)}
    assert j["worst_building"] == {"building": "A", "value": pytest.approx(0.35)}
    assert j["delta_vs_baseline"] == pytest.approx(((0.4 - 0.8) + 0 + (0.3 - 0.7) + 0) / 4)
    # Topological error: higher is worse.
    assert s["fov360"]["topological_error"]["worst_building"]["building"] == "A"
    assert s["baseline"]["topological_error"]["worst_building"] == {"building": "B", "value": pytest.approx(0.03)}
    lang = s["fov360"]["semantic_language"]
    assert lang["tours"] == 2 and lang["mean"] == pytest.approx(0.55) and set(lang["per_seed"]) == {"0"}
    assert lang["delta_vs_baseline"] == pytest.approx(((0.5 - 0.7) + 0.0) / 2)


def _narrated(variant: str, building: str, seed: int, jaccard: float, topo: float, dense: float, third: float,
              sem_dense: float) -> dict:
    row = _row(variant, building, seed, jaccard, topo, sem_dense)
    row |= {"S_c_ratio": 0.95, "narrators": ["dense", "third"], "language_gain": dense, "language": True,
            "length_m": 100.0, "nodes": 90, "true_rooms": 10, "regions": 9, "utterances": 12, "seconds": 1.0,
            "narrator_metrics": ["semantic_language_dense", "language_gain_dense", "semantic_language_third",
                                 "language_gain_third"],
            "semantic_language_dense": sem_dense, "language_gain_dense": dense, "utterances_dense": 12,
            "semantic_language_third": 0.6, "language_gain_third": third, "utterances_third": 4}
    return row


def test_targets_pool_every_tour_and_count_negative_gains() -> None:
    from benchmarks.mapping.varied_tours import TARGETS, report, targets

    rows = [
        _narrated("baseline", "A", 0, 0.9, 0.00, 20.0, 6.0, 0.90), _narrated("baseline", "B", 0, 0.6, 0.06, 10.0, -2.0, 0.80),
        _narrated("baseline", "A", 1, 0.8, 0.00, 30.0, 8.0, 0.92), _narrated("baseline", "B", 1, 0.5, 0.04, 16.0, 4.0, 0.84),
        _narrated("furniture", "A", 0, 0.9, 0.00, 18.0, 7.0, 0.88), _narrated("furniture", "B", 0, 0.7, 0.02, 14.0, 9.0, 0.86),
    ]
    got = {t["key"] + ":" + t["kind"]: t for t in targets(rows)}
    assert len(got) == len(TARGETS)
    j, jw = got["jaccard:min"], got["jaccard:worst_min"]
    assert j["mean"] == pytest.approx(4.4 / 6) and j["met"] is False
    assert j["per_seed"] == {"0": pytest.approx(3.1 / 4), "1": pytest.approx(0.65)}
    assert jw["worst_building"] == {"building": "B", "value": pytest.approx(0.6)} and jw["met"] is True
    # Topological error: higher is worse; B's mean 0.04 is within 5 %, the pooled mean 0.02 within 2 %.
    tw = got["topological_error:worst_max"]
    assert tw["worst_building"]["building"] == "B" and tw["worst_building"]["value"] == pytest.approx(0.04)
    assert tw["met"] is True and got["topological_error:max"]["met"] is True
    assert tw["worst_tour"] == {"building": "B", "seed": 0, "value": pytest.approx(0.06)}
    neg = got["language_gain_*:no_negative"]
    assert neg["tours"] == 12 and neg["mean"] == 1.0 and neg["met"] is False
    assert neg["negative_tours"] == ["B/0 (third -2.0)"] and neg["per_seed"] == {"0": 1.0, "1": 0.0}
    assert got["language_gain_dense:min"]["mean"] == pytest.approx(18.0) and got["language_gain_dense:min"]["met"]
    assert got["language_gain_third:min"]["mean"] == pytest.approx(32 / 6) and got["language_gain_third:min"]["met"]
    # The visited-rooms narrator's target is "not run" when no tour carries it.
    assert got["language_gain_third_visited:min"]["met"] is None and got["language_gain_third_visited:min"]["tours"] == 0
    sem = got["semantic_language_dense:min"]
    assert sem["mean"] == pytest.approx(5.2 / 6) and sem["met"] is True
    # Without language runs a language target is "not run", never met.
    bare = [r | {"narrator_metrics": [], "narrators": []} for r in rows]
    for r in bare:
        for k in ("semantic_language_dense", "language_gain_dense", "semantic_language_third", "language_gain_third"):
            r.pop(k)
    assert {t["key"]: t["met"] for t in targets(bare)}["language_gain_dense"] is None
    text = report(rows, summarise(rows), 10, narrators=("dense", "third"))
    assert "| language gain >= 0 on every tour (negative tours) | 0 tours < 0 | 12 | 1 negative: B/0 (third -2.0) |" in text
    assert "| segmentation Jaccard, mean | ≥ 75.0 % | 6 | 73.3 % | 0: 77.5 %, 1: 65.0 % | B 60.0 % | 50.0 % (B/1) | **no** |" in text
    assert "| baseline | third | 4 | 4.0 | 60.0 (A 60.0) | +4.0 (B +1.0) | -2.0 (B/0) | 1 (B/0) |" in text
