"""A floor model: occupancy grid, room-id image, and per room a category and an appearance class.

Pixel ``(row, col)`` covers ``x in [col·res, (col+1)·res]`` and ``y in [(H-row-1)·res, (H-row)·res]``
(row 0 at the top of the image, y up, as the floor-plan PNGs are drawn). Every free pixel belongs to
exactly one room (doorway pixels to the nearest room, as ``truth.jsonl`` requires); occupied pixels have
room index ``-1``. An optional furniture mask marks free pixels of the plan that furniture fills: the laser
and the tour planner see it (:attr:`FloorPlan.obstacles`), the rooms (truth, categories, relations) do not.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

Category = Literal["conference_room", "elevator_lobby", "hallway", "lab", "lounge", "office"]
Appearance = Literal["room", "hallway", "open_area"]
CATEGORIES: tuple[Category, ...] = ("conference_room", "elevator_lobby", "hallway", "lab", "lounge", "office")
APPEARANCE_CLASSES: tuple[Appearance, ...] = ("room", "hallway", "open_area")

#: Rooms at least this large (m²) look like an open area to a laser/camera classifier.
OPEN_AREA_M2 = 40.0
#: Openings narrower than this many 4-neighbour pixel pairs (0.25 m) are not doorways (corners, specks).
MIN_OPENING_PX = 5


def load_vocabulary() -> dict[str, list[str]]:
    """Category → label words, from ``mapping/data/default_vocabulary.json``."""
    text = resources.files("mapping").joinpath("data/default_vocabulary.json").read_text()
    return {k: list(v) for k, v in json.loads(text)["categories"].items()}


def appearance_of(category: str, area_m2: float) -> Appearance:
    """The appearance class a room shows: hallways look like hallways, big rooms like open areas."""
    if category == "hallway":
        return "hallway"
    return "open_area" if area_m2 >= OPEN_AREA_M2 else "room"


@dataclass(frozen=True)
class Room:
    """One ground-truth region. ``id`` is ``"R<index+1>"``; ``anchor`` is its most open free point."""

    index: int
    category: Category
    appearance: Appearance
    area: float
    centroid: tuple[float, float]
    anchor: tuple[float, float]
    anchor_clearance: float
    elongation: float
    width: float

    @property
    def id(self) -> str:
        return f"R{self.index + 1}"


#: Metres per pixel of a floor drawn at the ipa package's nominal scale (the ipa plans with a measured scale:
#: ``mapping.simulation.ipa_floor.PLAN_RESOLUTION``).
DEFAULT_RESOLUTION = 0.05


@dataclass(frozen=True, eq=False)
class FloorPlan:
    """Occupancy ``(H, W)`` bool (True = occupied), room index ``(H, W)`` int32, rooms, resolution in m/px;
    ``furniture`` ``(H, W)`` bool (free in ``occupied``, filled by furniture) or None."""

    name: str
    occupied: NDArray[np.bool_]
    room_index: NDArray[np.int32]
    rooms: tuple[Room, ...]
    resolution: float = DEFAULT_RESOLUTION
    meta: dict[str, str] = field(default_factory=dict)
    furniture: NDArray[np.bool_] | None = None

    @cached_property
    def obstacles(self) -> NDArray[np.bool_]:
        """What the laser hits and the robot drives round: walls, and furniture when there is any."""
        return self.occupied if self.furniture is None else self.occupied | self.furniture

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape  # type: ignore[return-value]

    def world_to_pixel(self, xy: ArrayLike) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """``(N, 2)`` metres → (rows, cols), unclipped."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        h = self.shape[0]
        cols = np.floor(xy[:, 0] / self.resolution).astype(np.intp)
        rows = np.floor(h - xy[:, 1] / self.resolution).astype(np.intp)
        return rows, cols

    def pixel_to_world(self, rows: ArrayLike, cols: ArrayLike) -> NDArray[np.float64]:
        """Pixel centres → ``(N, 2)`` metres."""
        rows = np.asarray(rows, dtype=float).ravel()
        cols = np.asarray(cols, dtype=float).ravel()
        return np.column_stack([(cols + 0.5) * self.resolution, (self.shape[0] - rows - 0.5) * self.resolution])

    def region_at(self, xy: ArrayLike) -> NDArray[np.int32]:
        """Room index under each point, ``-1`` on walls or outside the map."""
        rows, cols = self.world_to_pixel(xy)
        h, w = self.shape
        inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
        out = np.full(rows.shape, -1, dtype=np.int32)
        out[inside] = self.room_index[rows[inside], cols[inside]]
        return out

    @cached_property
    def clearance(self) -> NDArray[np.float64]:
        """Metres from each pixel centre to the nearest obstacle pixel's edge (0 on walls and furniture)."""
        d = ndimage.distance_transform_edt(~self.obstacles) * self.resolution
        return np.maximum(d - 0.5 * self.resolution, 0.0)

    def clearance_at(self, xy: ArrayLike) -> NDArray[np.float64]:
        rows, cols = self.world_to_pixel(xy)
        h, w = self.shape
        inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
        out = np.zeros(rows.shape)
        out[inside] = self.clearance[rows[inside], cols[inside]]
        return out

    @property
    def extent(self) -> tuple[float, float]:
        """Width and height in metres."""
        return self.shape[1] * self.resolution, self.shape[0] * self.resolution


def assign_free_pixels(occupied: NDArray[np.bool_], seeds: NDArray[np.int32]) -> NDArray[np.int32]:
    """Give every free pixel without a room (doorways) the room of the nearest seeded pixel."""
    has_room = seeds >= 0
    if not has_room.any():
        raise ValueError("no room pixels to grow from")
    _, (ri, ci) = ndimage.distance_transform_edt(~has_room, return_indices=True)
    out = seeds[ri, ci].astype(np.int32)
    out[occupied] = -1
    return out


def room_shape_stats(mask: NDArray[np.bool_], clearance_px: NDArray[np.float64], resolution: float) -> tuple[float, float, float]:
    """Area (m²), width (m) and elongation of one room's pixels.

    Width is twice the largest inscribed radius in the room itself (walls *and* other rooms bound it), so a
    corridor of width w has width ≈ w; elongation is ``area / width²``, ≈ length / width for a corridor.
    """
    area = float(mask.sum()) * resolution**2
    width = max(2.0 * float(clearance_px[mask].max()) * resolution, resolution)
    return area, width, area / width**2


def build_floor(
    name: str,
    occupied: NDArray[np.bool_],
    seeds: NDArray[np.int32],
    categories: list[Category],
    *,
    resolution: float = DEFAULT_RESOLUTION,
    meta: dict[str, str] | None = None,
) -> FloorPlan:
    """Assemble a :class:`FloorPlan` from room seeds (doorways filled in) and one category per room."""
    done = ((seeds >= 0) != occupied).all()
    room_index = seeds.astype(np.int32) if done else assign_free_pixels(occupied, seeds)
    free_clear = ndimage.distance_transform_edt(~occupied)
    rooms: list[Room] = []
    h = occupied.shape[0]
    objects = ndimage.find_objects(room_index + 1, max_label=len(categories))
    for i, cat in enumerate(categories):
        sl = objects[i]
        if sl is None:
            raise ValueError(f"room {i} has no pixels")
        mask = room_index[sl] == i
        own = ndimage.distance_transform_edt(np.pad(mask, 1))[1:-1, 1:-1]
        area, width, elong = room_shape_stats(mask, own, resolution)
        rr, cc = np.nonzero(mask)
        rr = rr + sl[0].start
        cc = cc + sl[1].start
        centroid = ((cc.mean() + 0.5) * resolution, (h - rr.mean() - 0.5) * resolution)
        k = int(np.argmax(free_clear[rr, cc]))
        anchor = ((cc[k] + 0.5) * resolution, (h - rr[k] - 0.5) * resolution)
        rooms.append(
            Room(
                index=i,
                category=cat,
                appearance=appearance_of(cat, area),
                area=area,
                centroid=(float(centroid[0]), float(centroid[1])),
                anchor=(float(anchor[0]), float(anchor[1])),
                anchor_clearance=float(free_clear[rr[k], cc[k]] * resolution - 0.5 * resolution),
                elongation=elong,
                width=width,
            )
        )
    return FloorPlan(name, occupied, room_index, tuple(rooms), resolution, dict(meta or {}))


def adjacency_counts(room_index: NDArray[np.int32]) -> dict[tuple[int, int], int]:
    """``(i, j)`` with ``i < j`` → number of 4-neighbour pixel pairs between rooms i and j (their opening)."""
    pairs: list[NDArray[np.int64]] = []
    for a, b in ((room_index[:, :-1], room_index[:, 1:]), (room_index[:-1, :], room_index[1:, :])):
        m = (a >= 0) & (b >= 0) & (a != b)
        lo = np.minimum(a[m], b[m]).astype(np.int64)
        hi = np.maximum(a[m], b[m]).astype(np.int64)
        pairs.append(lo * 100000 + hi)
    allp = np.concatenate(pairs)
    keys, counts = np.unique(allp, return_counts=True)
    return {(int(k // 100000), int(k % 100000)): int(c) for k, c in zip(keys, counts)}
