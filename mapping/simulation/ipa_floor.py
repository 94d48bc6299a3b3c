"""The real ipa_room_segmentation floor plans (Bormann et al. ICRA 2016) as :class:`FloorPlan` s.

Read from ``$SEMMAP_DATA/ipa_room_segmentation/test_maps`` (or ``../shared/data`` beside the checkout),
never copied. Binarisation follows the package's evaluation code (``SOURCE.md``): grey ``>= 250`` is
free; ground-truth rooms are the 8-connected white components of ``NAME_gt_segmentation.png`` larger
than 100 px. Free map pixels in no room (the doorway lines drawn into the ground truth, dropped
specks) go to the nearest room. With ``furniture=True`` the furniture of ``NAME_furnitures.png`` (plan-free pixels
that are not free there) is the floor's furniture mask: scans and the planner see it, the rooms stay the plan's.

The maps carry no categories, so each room gets one by the documented geometric rule in
:func:`categorise_rooms` (see ``docs/simulator.md``).

Scale: a plan is read at its measured metres per pixel (:data:`PLAN_RESOLUTION`), else at
:data:`DEFAULT_RESOLUTION`.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image
from scipy import ndimage

from mapping.errors import InputError
from mapping.simulation.floor_plan import (
    DEFAULT_RESOLUTION,
    MIN_OPENING_PX,
    Category,
    FloorPlan,
    adjacency_counts,
    appearance_of,
    assign_free_pixels,
    build_floor,
)

IPA_MAPS: tuple[str, ...] = (
    "lab_ipa", "lab_c_scan", "Freiburg52_scan", "Freiburg79_scan", "lab_b_scan", "lab_intel",
    "Freiburg101_scan", "lab_d_scan", "lab_f_scan", "lab_a_scan", "NLB",
    "office_a", "office_b", "office_c", "office_d", "office_e", "office_f", "office_g", "office_h", "office_i",
)
_MIN_ROOM_PX = 100

#: Measured metres per pixel of the plans a real laser log was registered to; the only place these figures live.
#: Freiburg79_scan and Freiburg101_scan: ``benchmarks/results/radish_registration.json`` (the Radish corrected logs
#: freiburg-079 / freiburg-101 registered to the plans' walls by ``benchmarks.mapping.radish_registration``, the
#: fitted ``transform.resolution``, commit a1492ab581). lab_intel: issue #19's notes (a registration of the Intel
#: log to the plan made when the issue was filed; the project keeps the Intel pairing as an independent check and
#: registers nothing on it itself).
PLAN_RESOLUTION: dict[str, float] = {
    "Freiburg79_scan": 0.0601,
    "Freiburg101_scan": 0.0495,
    "lab_intel": 0.0427,
}


def plan_resolution(name: str) -> float:
    """Metres per pixel of ipa plan ``name``: its measured scale, else :data:`DEFAULT_RESOLUTION`."""
    return PLAN_RESOLUTION.get(name, DEFAULT_RESOLUTION)

# Category rule thresholds (docs/simulator.md, "Categories of ipa rooms").
HALLWAY_ELONGATION = 4.0
HALLWAY_MAX_WIDTH = 3.5
HUB_ELONGATION = 2.5
HUB_MIN_DEGREE = 4
LOBBY_AREA = (6.0, 60.0)
LOBBY_MAX_ELONGATION = 3.0
#: Large rooms: at least this many times the median non-hallway room, and at least LARGE_MIN_M2.
LARGE_FACTOR = 2.0
LARGE_MIN_M2 = 20.0
LAB_FACTOR = 4.0
CONFERENCE_MAX_ELONGATION = 1.6


def default_data_dir() -> Path:
    """``$SEMMAP_DATA`` or ``shared/data`` beside the repository checkout."""
    env = os.environ.get("SEMMAP_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[3] / "shared" / "data"


def _grey(path: Path) -> NDArray[np.uint8]:
    if not path.is_file():
        raise InputError(path, 0, "", "map image not found (set SEMMAP_DATA to the shared data folder)")
    try:
        with Image.open(path) as im:
            if im.mode in ("LA", "RGBA", "PA"):
                im = im.convert("RGBA").convert("RGB")
            return np.asarray(im.convert("L"))
    except OSError as exc:
        raise InputError(path, 0, "", f"image does not decode ({exc})") from None


def categorise_rooms(
    area: list[float], width: list[float], elongation: list[float], adjacency: dict[tuple[int, int], int]
) -> list[Category]:
    """Give each room a category from its shape and doorways (rule in ``docs/simulator.md``).

    1. hallway: elongation ≥ 4 and width ≤ 3.5 m (a long narrow room), or a hub: ≥ 4 doorways and
       elongation ≥ 2.5.
    2. elevator lobby: at most one, the compact (elongation ≤ 3) 6-40 m² room with a doorway to a
       hallway and the most doorways (≥ 2); ties go to the larger room.
    3. with ``med`` the median area of the rooms left: lab ≥ 4·med (and ≥ 20 m²); from 2·med (and
       ≥ 20 m²) conference room when elongation ≤ 1.6, else lounge; the rest office. Relative sizes,
       because the drawn ipa maps differ in scale (office_g/office_i rooms are several times lab_ipa's).
    """
    n = len(area)
    doors = [[j for (a, b), c in adjacency.items() if c >= MIN_OPENING_PX for j in (a, b) if i in (a, b) and j != i]
             for i in range(n)]
    cats: list[Category | None] = [None] * n
    for i in range(n):
        long_narrow = elongation[i] >= HALLWAY_ELONGATION and width[i] <= HALLWAY_MAX_WIDTH
        hub = len(doors[i]) >= HUB_MIN_DEGREE and elongation[i] >= HUB_ELONGATION
        if long_narrow or hub:
            cats[i] = "hallway"
    lobby_cands = [
        i for i in range(n)
        if cats[i] is None and LOBBY_AREA[0] <= area[i] <= LOBBY_AREA[1] and elongation[i] <= LOBBY_MAX_ELONGATION
        and len(doors[i]) >= 2 and any(cats[j] == "hallway" for j in doors[i])
    ]
    if lobby_cands:
        cats[max(lobby_cands, key=lambda i: (len(doors[i]), area[i]))] = "elevator_lobby"
    rest = [i for i in range(n) if cats[i] is None]
    med = float(np.median([area[i] for i in rest])) if rest else 0.0
    for i in rest:
        if area[i] >= max(LAB_FACTOR * med, LARGE_MIN_M2):
            cats[i] = "lab"
        elif area[i] >= max(LARGE_FACTOR * med, LARGE_MIN_M2):
            cats[i] = "conference_room" if elongation[i] <= CONFERENCE_MAX_ELONGATION else "lounge"
        else:
            cats[i] = "office"
    return [c for c in cats if c is not None]


def ipa_floor(
    name: str, *, data_dir: str | Path | None = None, resolution: float | None = None, furniture: bool = False
) -> FloorPlan:
    """Load map ``name`` (one of :data:`IPA_MAPS`) with its ground-truth rooms and rule-based categories;
    ``resolution`` (m/px): the plan's scale, by default :func:`plan_resolution`; ``furniture``: with the furniture
    of ``NAME_furnitures.png`` as obstacles (rooms unchanged)."""
    if resolution is None:
        resolution = plan_resolution(name)
    base = Path(data_dir) if data_dir is not None else default_data_dir()
    folder = base / "ipa_room_segmentation" / "test_maps"
    if not folder.is_dir() and (base / "test_maps").is_dir():
        folder = base / "test_maps"
    free = _grey(folder / f"{name}.png") >= 250
    gt = _grey(folder / f"{name}_gt_segmentation.png") >= 250
    if gt.shape != free.shape:
        raise InputError(folder / f"{name}_gt_segmentation.png", 0, "size",
                         f"{gt.shape[::-1]} differs from the map's {free.shape[::-1]}")
    labels, n = ndimage.label(gt, structure=np.ones((3, 3), dtype=bool))
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    keep = np.flatnonzero(sizes > _MIN_ROOM_PX)
    keep = keep[keep > 0]
    # Rooms numbered in raster order of their first pixel (deterministic, and stable across runs).
    lut = np.full(n + 1, -1, dtype=np.int32)
    lut[keep] = np.arange(keep.size, dtype=np.int32)
    seeds = lut[labels]
    seeds[~free] = -1
    occupied = ~free
    # Free pixels not connected to any room pixel (specks outside the building) become walls.
    comp, _ = ndimage.label(free, structure=np.ones((3, 3), dtype=bool))
    good = np.unique(comp[seeds >= 0])
    occupied |= ~np.isin(comp, good[good > 0])
    room_index = assign_free_pixels(occupied, seeds)
    m = keep.size
    present = np.bincount(room_index[room_index >= 0], minlength=m) > 0
    if not present.all():
        remap = np.cumsum(present) - 1
        room_index = np.where(room_index >= 0, remap[np.maximum(room_index, 0)], -1).astype(np.int32)
        m = int(present.sum())
    # Shape statistics first (with placeholder categories), then the category rule on them.
    probe = build_floor(name, occupied, room_index, ["office"] * m, resolution=resolution,
                        meta={"source": f"ipa_room_segmentation/test_maps/{name}.png"})
    cats = categorise_rooms(
        [r.area for r in probe.rooms], [r.width for r in probe.rooms], [r.elongation for r in probe.rooms],
        adjacency_counts(room_index),
    )
    rooms = tuple(replace(r, category=c, appearance=appearance_of(c, r.area)) for r, c in zip(probe.rooms, cats))
    if not furniture:
        return replace(probe, rooms=rooms)
    path = folder / f"{name}_furnitures.png"
    furn = _grey(path) < 250
    if furn.shape != free.shape:
        raise InputError(path, 0, "size", f"{furn.shape[::-1]} differs from the map's {free.shape[::-1]}")
    meta = {**probe.meta, "furniture": f"ipa_room_segmentation/test_maps/{name}_furnitures.png"}
    return replace(probe, rooms=rooms, meta=meta, furniture=furn & ~occupied)
