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
