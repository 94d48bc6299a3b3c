"""Each ipa plan at its measured scale: one table (``PLAN_RESOLUTION``), from the registration results, used by
``ipa_floor`` and both ``ipa:`` floor specs; a plan without an entry stays at 0.05 m/px."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mapping.simulation.floor_plan import DEFAULT_RESOLUTION
from mapping.simulation.ipa_floor import PLAN_RESOLUTION, ipa_floor, plan_resolution
from mapping.simulation.simulator import floor_from_spec

REGISTRATION = Path(__file__).resolve().parents[2] / "benchmarks" / "results" / "radish_registration.json"


def test_table_holds_the_registration_results() -> None:
    """The Freiburg entries are the fitted scales of benchmarks/results/radish_registration.json (to 5e-5 m/px)."""
    rows = json.loads(REGISTRATION.read_text())["results"]
    fitted = {r["plan"]: r["transform"]["resolution"] for r in rows}
    assert set(fitted) == {"Freiburg79_scan", "Freiburg101_scan"}
    for plan, res in fitted.items():
        assert PLAN_RESOLUTION[plan] == pytest.approx(res, abs=5e-5), plan
    assert plan_resolution("lab_ipa") == DEFAULT_RESOLUTION == 0.05


@pytest.mark.realdata
@pytest.mark.parametrize("spec", ["ipa:Freiburg79_scan", "ipa:Freiburg79_scan+furniture"])
def test_measured_plan_is_drawn_at_its_scale(shared_data, spec: str) -> None:
    floor = floor_from_spec(spec, data_dir=shared_data)
    res = PLAN_RESOLUTION["Freiburg79_scan"]
    h, w = floor.shape
    assert floor.resolution == res
    assert floor.extent == pytest.approx((w * res, h * res))
    # Room areas in m² are pixels × the measured scale squared (not × 0.05²).
    px = np.bincount(floor.room_index[floor.room_index >= 0], minlength=len(floor.rooms))
    assert [r.area for r in floor.rooms] == pytest.approx((px * res**2).tolist())
    # A wall pixel's centre maps to the metric point pixels × scale.
    rr, cc = np.argwhere(floor.occupied)[0]
    assert floor.pixel_to_world([rr], [cc])[0] == pytest.approx([(cc + 0.5) * res, (h - rr - 0.5) * res])


@pytest.mark.realdata
def test_plan_without_entry_stays_at_default(shared_data) -> None:
    for spec in ("ipa:lab_ipa", "ipa:lab_ipa+furniture"):
        floor = floor_from_spec(spec, data_dir=shared_data)
        assert floor.resolution == 0.05
        assert floor.extent == pytest.approx((floor.shape[1] * 0.05, floor.shape[0] * 0.05))
    # An explicit scale still wins (the real-scan benchmarks load a plan at a fitted transform's scale).
    assert ipa_floor("Freiburg79_scan", data_dir=shared_data, resolution=0.05).resolution == 0.05
