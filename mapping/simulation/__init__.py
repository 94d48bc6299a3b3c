"""Guided-tour simulator: floor plans (generated or the real ipa maps), tours, sensors and narration."""

from __future__ import annotations

from mapping.simulation.floor_plan import APPEARANCE_CLASSES, CATEGORIES, FloorPlan, Room, load_vocabulary
from mapping.simulation.generated_floor import generated_floor
from mapping.simulation.ipa_floor import IPA_MAPS, ipa_floor
from mapping.simulation.simulator import Tour, simulate_tour

__all__ = [
    "APPEARANCE_CLASSES",
    "CATEGORIES",
    "IPA_MAPS",
    "FloorPlan",
    "Room",
    "Tour",
    "generated_floor",
    "ipa_floor",
    "load_vocabulary",
    "simulate_tour",
]
