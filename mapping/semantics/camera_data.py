"""Labelled camera frames for the camera scene classifier, rendered in simulated buildings.

Frames come from the simulator's camera (:mod:`mapping.simulation.camera`) at random free poses (clearance
≥ 0.3 m, uniform heading) of the ipa test maps (categories by the simulator's room rule) and of generated
floors; each frame is labelled with the appearance class of the room it was taken in. The folder layout is
what ``semmap train-camera`` reads, ``OUT/<class>/<building>__<k>.png``, so whole buildings can be held out
by name (``--holdout-buildings``). Model card: ``docs/models/camera-classifier.md``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from PIL import Image

from mapping.simulation.camera import CameraRenderer
from mapping.simulation.floor_plan import FloorPlan

#: Separates the building from the frame number in a file name (``office_a__0007.png``).
BUILDING_SEP = "__"


def building_of(path: Path) -> str:
    """The building a frame of a camera set was rendered in (its name before ``__``; the whole stem otherwise)."""
    return path.stem.split(BUILDING_SEP, 1)[0]


def render_frames(
    floor: FloorPlan, *, count: int, rng: np.random.Generator, min_clearance: float = 0.3
) -> list[tuple[np.ndarray, str]]:
    """``count`` frames at random free poses of ``floor``, each with its room's appearance class."""
    clear = floor.clearance
    ok = np.flatnonzero(((floor.room_index >= 0) & (clear >= min_clearance)).ravel())
    if ok.size == 0:
        raise ValueError(f"{floor.name}: no free pixel with {min_clearance} m clearance")
    pick = rng.choice(ok, size=count, replace=ok.size < count)
    rows, cols = np.unravel_index(pick, floor.shape)
    renderer = CameraRenderer(floor)
    out = []
    for r, c in zip(rows, cols):
        x, y = floor.pixel_to_world([r], [c])[0] + rng.uniform(-0.4, 0.4, size=2) * floor.resolution
        frame = renderer.render(np.array([x, y, rng.uniform(-math.pi, math.pi)]), rng)
        out.append((frame, floor.rooms[int(floor.room_index[r, c])].appearance))
    return out


def write_camera_set(
    out: str | Path, floors: list[FloorPlan], *, per_building: int, seed: int
) -> dict[str, dict[str, int]]:
    """Render ``per_building`` frames of each floor into ``out/<class>/<building>__<k>.png``; counts per building."""
    root = Path(out)
    counts: dict[str, dict[str, int]] = {}
    for i, floor in enumerate(floors):
        rng = np.random.default_rng([seed, i])
        per: dict[str, int] = {}
        for k, (frame, cls) in enumerate(render_frames(floor, count=per_building, rng=rng)):
            (root / cls).mkdir(parents=True, exist_ok=True)
            Image.fromarray(frame).save(root / cls / f"{floor.name}{BUILDING_SEP}{k:04d}.png")
            per[cls] = per.get(cls, 0) + 1
        counts[floor.name] = dict(sorted(per.items()))
    return counts
