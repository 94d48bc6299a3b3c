"""Shared by the real-scan benchmarks: the Radish corrected logs paired with the ipa plans of their buildings.

Pairs (``radish_corrected_logs/SOURCE.md``): ``freiburg-079`` ↔ ``Freiburg79_scan``, ``freiburg-101`` ↔
``Freiburg101_scan``. The third pairing in those folders (Intel ↔ ``lab_intel``) is an independent check of the
project's figures and is deliberately not listed: nothing here is fit or scored on it.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from benchmarks.data import data_root
from mapping.evaluation.plan_registration import PlanTransform
from mapping.events import AnyEvent, ScanEvent
from mapping.io.carmen import read_carmen
from mapping.odometry import posed_scans

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results"
REGISTRATION_JSON = RESULTS / "radish_registration.json"

#: log name → ipa plan name.
BUILDINGS: dict[str, str] = {"freiburg-079": "Freiburg79_scan", "freiburg-101": "Freiburg101_scan"}


@dataclass
class RealLog:
    name: str
    plan: str
    events: list[AnyEvent]
    scans: list[tuple[ScanEvent, NDArray[np.float64]]]


def log_path(name: str) -> Path:
    return data_root() / "radish_corrected_logs" / f"{name}-corrected.log.gz"


def plan_path(plan: str) -> Path:
    return data_root() / "ipa_room_segmentation" / "test_maps" / f"{plan}.png"


def require_data() -> None:
    """Exit with a message when the shared data is not there."""
    missing = [p for n, pl in BUILDINGS.items() for p in (log_path(n), plan_path(pl)) if not p.is_file()]
    if missing:
        sys.exit(f"real data not found ({missing[0]}): set SEMMAP_DATA to the shared data folder")


def load_log(name: str) -> RealLog:
    """A corrected log as events (its SLAM-corrected FLASER poses as odometry) and as posed scans."""
    events = list(read_carmen(log_path(name), pose_source="flaser"))
    return RealLog(name, BUILDINGS[name], events, list(posed_scans(events)))


def plan_occupied(plan: str) -> NDArray[np.bool_]:
    """The plan image binarised as ipa's evaluation does: grey >= 250 free, the rest occupied."""
    with Image.open(plan_path(plan)) as im:
        rgb = im.convert("RGBA").convert("RGB") if im.mode in ("LA", "RGBA", "PA") else im
        return np.asarray(rgb.convert("L")) < 250


def transform_from_json(row: dict[str, object]) -> PlanTransform:
    t = row["transform"]
    assert isinstance(t, dict)
    return PlanTransform(theta=float(t["theta"]), tx=float(t["tx"]), ty=float(t["ty"]),
                         resolution=float(t["resolution"]), mirrored=bool(t["mirrored"]))
