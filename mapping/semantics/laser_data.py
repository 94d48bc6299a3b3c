"""Labelled laser scans for the laser scene classifier: simulated in generated floors and in the ipa maps.

A :class:`LabelledMap` is an occupancy grid with an appearance class per free pixel (``-1`` = unlabelled).
Scans are cast from random free poses (clearance ≥ 0.3 m, uniform heading) with the simulator's laser
(:class:`~mapping.config.SimulationConfig`: beams, field of view, range, noise, dropouts).

Labels (documented in ``docs/models/laser-classifier.md``):

- generated floors and ipa TEST maps (:func:`mapping.simulation.ipa_floor.ipa_floor`): each room's
  appearance from the simulator's rule (hallway category → ``hallway``; ≥ 40 m² → ``open_area``; else ``room``);
- ipa TRAINING maps (``training_maps/voronoi_random_field/training_*.png``): the hand labels, grey 115 =
  hallway, 77 = room (a 4-connected room component of ≥ 40 m² → ``open_area``), 179 = doorway (unlabelled).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image
from scipy import ndimage

from mapping.config import SimulationConfig
from mapping.simulation.floor_plan import OPEN_AREA_M2, FloorPlan
from mapping.simulation.raycast import cast_rays

CLASSES: tuple[str, ...] = ("room", "hallway", "open_area")
#: ipa test maps of buildings that have no training map (the issue's held-out set).
HELD_OUT_MAPS: tuple[str, ...] = (
    "Freiburg79_scan", "lab_b_scan", "lab_f_scan", "office_a", "office_b", "office_c", "office_d", "office_f",
    "office_g", "office_i",
)
#: ipa test maps of the buildings the training maps show (usable for training).
SAME_BUILDING_MAPS: tuple[str, ...] = (
    "lab_ipa", "lab_c_scan", "Freiburg52_scan", "lab_intel", "Freiburg101_scan", "lab_d_scan", "lab_a_scan", "NLB",
    "office_e", "office_h",
)
VORONOI_TRAINING: tuple[str, ...] = (
    "training_Fr101.png", "training_Fr52.png", "training_NLB_furniture.png", "training_intel.png",
    "training_lab_c_furnitures.png", "training_lab_d_furniture.png", "training_lab_ipa.png",
    "training_office_e.png", "training_office_h.png",
)
_ROOM, _HALL = 77, 115


@dataclass(frozen=True, eq=False)
class LabelledMap:
    """``occupied`` (H, W) bool, ``label`` (H, W) int8 class index into :data:`CLASSES` or -1."""

    name: str
    occupied: NDArray[np.bool_]
    label: NDArray[np.int8]
    resolution: float = 0.05


def from_floor(floor: FloorPlan) -> LabelledMap:
    """Each room's pixels take the room's appearance class."""
    lut = np.array([CLASSES.index(r.appearance) for r in floor.rooms] + [-1], dtype=np.int8)
    label = lut[floor.room_index]  # room_index -1 → last entry (-1)
    return LabelledMap(floor.name, floor.occupied, label, floor.resolution)


def from_voronoi_training(path: str | Path, *, resolution: float = 0.05) -> LabelledMap:
    """A hand-labelled ipa training map (77 room, 115 hallway, 179 doorway, 0 obstacle)."""
    grey = np.asarray(Image.open(path).convert("L"))
    occupied = grey == 0
    label = np.full(grey.shape, -1, dtype=np.int8)
    label[grey == _HALL] = CLASSES.index("hallway")
    room = grey == _ROOM
    comp, n = ndimage.label(room)
    area = np.bincount(comp.ravel(), minlength=n + 1) * resolution**2
    big = area >= OPEN_AREA_M2
    big[0] = False
    label[room] = CLASSES.index("room")
    label[room & big[comp]] = CLASSES.index("open_area")
    return LabelledMap(Path(path).stem, occupied, label, resolution)


def sample_scans(
    lmap: LabelledMap, *, count: int, config: SimulationConfig, rng: np.random.Generator, min_clearance: float = 0.3
) -> tuple[NDArray[np.float64], NDArray[np.float64], list[str]]:
    """``count`` scans from random labelled free poses: ranges (N, beams), beam angles (beams,), class names."""
    clear = ndimage.distance_transform_edt(~lmap.occupied) * lmap.resolution
    ok = np.flatnonzero(((lmap.label >= 0) & (clear >= min_clearance)).ravel())
    if ok.size == 0:
        raise ValueError(f"{lmap.name}: no labelled free pixel with {min_clearance} m clearance")
    pick = rng.choice(ok, size=count, replace=ok.size < count)
    rows, cols = np.unravel_index(pick, lmap.occupied.shape)
    h = lmap.occupied.shape[0]
    jitter = rng.uniform(0.1, 0.9, size=(count, 2))  # off pixel corners (ambiguous ray casts)
    xy = np.column_stack([(cols + jitter[:, 0]) * lmap.resolution, (h - rows - jitter[:, 1]) * lmap.resolution])
    theta = rng.uniform(-math.pi, math.pi, size=count)
    half = math.radians(config.fov_deg) / 2.0
    beams = -half + np.arange(config.beams) * (2.0 * half / (config.beams - 1))
    angles = (theta[:, None] + beams[None, :]).ravel()
    r = cast_rays(lmap.occupied, lmap.resolution, np.repeat(xy, config.beams, axis=0), angles,
                  max_range=config.range_max).reshape(count, config.beams)
    r = r + config.range_noise_std * rng.standard_normal(r.shape)
    r[rng.random(r.shape) < config.dropout_rate] = np.inf
    r[(r < config.range_min) | (r > config.range_max)] = np.inf
    labels = [CLASSES[int(k)] for k in lmap.label[rows, cols]]
    return r, beams, labels
