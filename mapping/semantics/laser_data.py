"""Labelled laser scans for the laser scene classifier: simulated in generated floors and in the ipa maps.

A :class:`LabelledMap` is an occupancy grid with an appearance class per free pixel (``-1`` = unlabelled).
Scans are cast from random free poses (clearance ≥ 0.3 m, uniform heading) with the simulator's laser
(:class:`~mapping.config.SimulationConfig`: beams, field of view, range, noise, dropouts).

Labels (documented in ``docs/models/laser-classifier.md``):

- generated floors and ipa TEST maps (:func:`mapping.simulation.ipa_floor.ipa_floor`): each room's
  appearance from the simulator's rule (hallway category → ``hallway``; ≥ 40 m² → ``open_area``; else ``room``);
- ipa TRAINING maps (``training_maps/voronoi_random_field/training_*.png``): the hand labels, grey 115 =
  hallway, 77 = room (a 4-connected room component of ≥ 40 m² → ``open_area``), 179 = doorway (unlabelled).

Real scans see what empty plans do not draw. :func:`furnished` adds an ipa map's ``*_furnitures.png``
drawing to its walls (same labels), and a :class:`ScanAugmentation` makes the scans look more like a robot's:
random discs of clutter and people redrawn every ``batch`` scans, runs of beams with no return (glass, open
doors to the outside), and a share of poses away from walls heading along the longest free direction (robots
drive along corridors and through rooms, not facing a wall from 0.3 m).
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
#: The held-out maps whose scans measure a model's confusion table (``semmap train-laser --confusion-out``,
#: :mod:`mapping.semantics.laser_confusion`): :data:`HELD_OUT_MAPS` without the six buildings the varied test bed
#: scores (``benchmarks.mapping.varied_tours.BUILDINGS``), so the reliability the semantic layer gives a model is
#: never measured on a building it is scored on.
TABLE_MAPS: tuple[str, ...] = ("Freiburg79_scan", "office_a", "office_d", "office_i")
#: ipa test maps of the buildings the training maps show (usable for training). The Intel lab (``lab_intel``,
#: ``training_intel.png``) is left out: issue #19 keeps the Intel log ↔ ``lab_intel`` pairing as an independent
#: check that nothing is fit on.
SAME_BUILDING_MAPS: tuple[str, ...] = (
    "lab_ipa", "lab_c_scan", "Freiburg52_scan", "Freiburg101_scan", "lab_d_scan", "lab_a_scan", "NLB",
    "office_e", "office_h",
)
VORONOI_TRAINING: tuple[str, ...] = (
    "training_Fr101.png", "training_Fr52.png", "training_NLB_furniture.png",
    "training_lab_c_furnitures.png", "training_lab_d_furniture.png", "training_lab_ipa.png",
    "training_office_e.png", "training_office_h.png",
)
_ROOM, _HALL = 77, 115


@dataclass(frozen=True)
class ScanAugmentation:
    """How :func:`sample_scans` roughens ray-cast scans (``None`` there = exact scans of the plan)."""

    #: Clutter discs per m² of labelled free space, and their radius range (m): furniture legs, boxes, people.
    clutter_per_m2: float = 0.08
    clutter_radius: tuple[float, float] = (0.12, 0.45)
    #: Probability that a scan has a run of no-return beams, and the run's length range (degrees).
    glass_probability: float = 0.3
    glass_deg: tuple[float, float] = (5.0, 40.0)
    #: Share of poses placed like a robot's: clearance ≥ ``robot_clearance`` m, heading within
    #: ``robot_heading_deg`` (σ) of the longest of 36 probe rays.
    robot_share: float = 0.5
    robot_clearance: float = 0.5
    robot_heading_deg: float = 25.0
    #: A new clutter layout every ``batch`` scans.
    batch: int = 50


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


def furnished(floor: FloorPlan, furniture_png: str | Path) -> LabelledMap:
    """``floor`` with the obstacles of its ``*_furnitures.png`` drawing (grey < 250) added; labels unchanged."""
    grey = np.asarray(Image.open(furniture_png).convert("L"))
    if grey.shape != floor.occupied.shape:
        raise ValueError(f"{furniture_png}: size {grey.shape[::-1]} differs from the map's "
                         f"{floor.occupied.shape[::-1]}")
    base = from_floor(floor)
    occupied = base.occupied | (grey < 250)
    label = np.where(occupied, -1, base.label).astype(np.int8)
    return LabelledMap(f"{floor.name}+furniture", occupied, label, floor.resolution)


def with_clutter(lmap: LabelledMap, aug: ScanAugmentation, rng: np.random.Generator) -> LabelledMap:
    """A copy of ``lmap`` with random clutter discs drawn on labelled free pixels."""
    free = np.flatnonzero(((lmap.label >= 0) & ~lmap.occupied).ravel())
    count = rng.poisson(aug.clutter_per_m2 * free.size * lmap.resolution**2)
    if count == 0 or free.size == 0:
        return lmap
    centres = np.unravel_index(rng.choice(free, size=count), lmap.occupied.shape)
    radii = rng.uniform(*aug.clutter_radius, size=count) / lmap.resolution
    blobs = np.zeros(lmap.occupied.shape, dtype=bool)
    blobs[centres] = True
    # Disc of each radius: the distance to the nearest centre below that centre's radius.
    dist, (ri, ci) = ndimage.distance_transform_edt(~blobs, return_indices=True)
    rad = np.zeros(lmap.occupied.shape)
    rad[centres] = radii
    occupied = lmap.occupied | (dist <= rad[ri, ci])
    return LabelledMap(lmap.name, occupied, np.where(occupied, -1, lmap.label).astype(np.int8), lmap.resolution)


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
    lmap: LabelledMap, *, count: int, config: SimulationConfig, rng: np.random.Generator, min_clearance: float = 0.3,
    augment: ScanAugmentation | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], list[str]]:
    """``count`` scans from random labelled free poses: ranges (N, beams), beam angles (beams,), class names."""
    if augment is None:
        return _cast(lmap, count=count, config=config, rng=rng, min_clearance=min_clearance)
    parts = []
    for start in range(0, count, augment.batch):
        n = min(augment.batch, count - start)
        cluttered = with_clutter(lmap, augment, rng)
        n_robot = int(rng.binomial(n, augment.robot_share))
        if n_robot:
            parts.append(_cast(cluttered, count=n_robot, config=config, rng=rng,
                               min_clearance=max(min_clearance, augment.robot_clearance),
                               heading_sigma=math.radians(augment.robot_heading_deg)))
        if n - n_robot:
            parts.append(_cast(cluttered, count=n - n_robot, config=config, rng=rng, min_clearance=min_clearance))
    r = np.vstack([p[0] for p in parts])
    beams = parts[0][1]
    labels = [c for p in parts for c in p[2]]
    half_glass = np.radians(augment.glass_deg) / 2.0
    for i in np.flatnonzero(rng.random(len(r)) < augment.glass_probability):
        centre, width = rng.uniform(beams[0], beams[-1]), rng.uniform(*half_glass)
        r[i, np.abs(beams - centre) < width] = np.inf
    return r, beams, labels


def _cast(
    lmap: LabelledMap, *, count: int, config: SimulationConfig, rng: np.random.Generator, min_clearance: float,
    heading_sigma: float | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], list[str]]:
    """Exact scans (plus the sensor's noise and dropouts) from random poses; heading uniform, or with
    ``heading_sigma`` drawn around the longest of 36 probe rays."""
    clear = ndimage.distance_transform_edt(~lmap.occupied) * lmap.resolution
    ok = np.flatnonzero(((lmap.label >= 0) & (clear >= min_clearance)).ravel())
    if ok.size == 0:
        raise ValueError(f"{lmap.name}: no labelled free pixel with {min_clearance} m clearance")
    pick = rng.choice(ok, size=count, replace=ok.size < count)
    rows, cols = np.unravel_index(pick, lmap.occupied.shape)
    h = lmap.occupied.shape[0]
    jitter = rng.uniform(0.1, 0.9, size=(count, 2))  # off pixel corners (ambiguous ray casts)
    xy = np.column_stack([(cols + jitter[:, 0]) * lmap.resolution, (h - rows - jitter[:, 1]) * lmap.resolution])
    if heading_sigma is None:
        theta = rng.uniform(-math.pi, math.pi, size=count)
    else:
        probe = np.linspace(-math.pi, math.pi, 36, endpoint=False)
        pr = cast_rays(lmap.occupied, lmap.resolution, np.repeat(xy, probe.size, axis=0), np.tile(probe, count),
                       max_range=config.range_max).reshape(count, probe.size)
        pr = np.where(np.isfinite(pr), pr, config.range_max) + 1e-3 * rng.random(pr.shape)  # ties at random
        theta = probe[pr.argmax(axis=1)] + heading_sigma * rng.standard_normal(count)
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
