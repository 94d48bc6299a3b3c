"""A simulated camera: low-resolution perspective frames ray cast from the floor plan (docs/simulator.md).

Per image column one ray is cast on the occupancy grid (:func:`mapping.simulation.raycast.cast_rays`); the
wall it hits spans the rows between the projections of the floor and of the ceiling at that depth, and the rows
below and above it are floor and ceiling points cast back onto the plan. Each surface point takes the texture
of the room it belongs to (the wall's room is the free side of the hit), and the texture depends on the
room's *category*: offices have shelving, labs tiled walls and benches, conference rooms a whiteboard and
chairs, lounges sofas and pictures, hallways doors and ceiling lights, elevator lobbies metal panels.

Every parameter of a category's look (periods, heights, contrasts, colours) is drawn per *building* from a
generator seeded by the floor's name and per room from the building's, so two buildings share the kind of
pattern but never its exact period, phase or colour: a classifier trained on some buildings has to
generalise to the others rather than memorise them. Shading falls off with depth, and each frame has
Gaussian sensor noise.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mapping.simulation.floor_plan import CATEGORIES, FloorPlan
from mapping.simulation.raycast import cast_rays

FloatArray = NDArray[np.float64]

#: Surface kinds of a frame, in the order of :class:`_Style`'s arrays.
_WALL, _FLOOR, _CEIL = 0, 1, 2
#: Reflectance falls off as ``1 / (1 + FALLOFF·depth)`` (a lamp on the camera, roughly).
FALLOFF = 0.06


@dataclass(frozen=True)
class CameraModel:
    """Pin-hole camera on the robot, looking along its heading."""

    width: int = 80
    height: int = 60
    hfov_deg: float = 90.0
    camera_height: float = 1.2
    wall_height: float = 2.6
    max_range: float = 30.0
    noise_std: float = 0.02

    @property
    def focal(self) -> float:
        return (self.width / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)


@dataclass(frozen=True)
class _Style:
    """One room's look: per category base pattern, drawn per building then per room."""

    wall: tuple[float, float, float]  # RGB reflectance
    floor: tuple[float, float, float]
    ceil: tuple[float, float, float]
    period: float  # metres, the main horizontal period of the wall pattern
    band: tuple[float, float]  # heights (m) of the category's feature band (shelves, whiteboard, sofa...)
    contrast: float
    floor_period: float
    phase: float


def _seed(*parts: object) -> int:
    return zlib.crc32("/".join(str(p) for p in parts).encode())


#: Per category: (wall period m, band heights m, contrast, floor tile m, base grey of wall / floor / ceiling).
_BASE: dict[str, tuple[float, tuple[float, float], float, float, tuple[float, float, float]]] = {
    "office": (0.35, (0.0, 2.0), 0.45, 0.15, (0.70, 0.45, 0.85)),
    "lab": (0.30, (0.8, 1.8), 0.35, 0.60, (0.80, 0.65, 0.90)),
    "conference_room": (0.70, (0.9, 2.0), 0.55, 0.20, (0.75, 0.40, 0.85)),
    "lounge": (1.60, (0.0, 0.8), 0.50, 0.12, (0.65, 0.55, 0.80)),
    "hallway": (4.00, (0.0, 2.1), 0.40, 0.80, (0.80, 0.70, 0.90)),
    "elevator_lobby": (1.20, (0.0, 2.6), 0.30, 1.00, (0.85, 0.75, 0.90)),
}


def room_styles(floor: FloorPlan, *, seed: int = 0) -> list[_Style]:
    """Each room's look: its category's pattern with this building's and this room's variation."""
    building = np.random.default_rng(_seed("camera-style", floor.name, seed))
    per_cat = {}
    for cat in CATEGORIES:
        period, band, contrast, tile, grey = _BASE[cat]
        tint = building.uniform(0.75, 1.2, size=3)
        per_cat[cat] = dict(
            period=period * building.uniform(0.7, 1.4), band=(band[0], band[1] * building.uniform(0.85, 1.1)),
            contrast=contrast * building.uniform(0.7, 1.3), tile=tile * building.uniform(0.7, 1.4),
            grey=np.clip(np.asarray(grey) * building.uniform(0.8, 1.15, size=3), 0.1, 1.0), tint=tint)
    styles = []
    for room in floor.rooms:
        r = np.random.default_rng(_seed("camera-room", floor.name, seed, room.index))
        b = per_cat[room.category]
        grey = np.clip(b["grey"] * r.uniform(0.92, 1.08, size=3), 0.05, 1.0)
        tint = np.clip(b["tint"] * r.uniform(0.95, 1.05, size=3), 0.5, 1.4)
        rgb = [tuple(float(v) for v in np.clip(g * tint / tint.mean(), 0.0, 1.0)) for g in grey]
        styles.append(_Style(wall=rgb[0], floor=rgb[1], ceil=rgb[2], period=float(b["period"] * r.uniform(0.9, 1.1)),
                             band=b["band"], contrast=float(b["contrast"]), floor_period=float(b["tile"]),
                             phase=float(r.uniform(0.0, 10.0))))
    return styles


def _wall_pattern(cat: NDArray[np.int_], u: FloatArray, v: FloatArray, period: FloatArray, lo: FloatArray,
                  hi: FloatArray, contrast: FloatArray) -> FloatArray:
    """Multiplicative modulation (around 1) of wall reflectance at along-wall ``u`` and height ``v`` (metres)."""
    x = u / period
    frac = x - np.floor(x)
    band = (v >= lo) & (v <= hi)
    out = np.ones_like(u)
    name = {c: i for i, c in enumerate(CATEGORIES)}
    # office: shelving, narrow vertical boards with horizontal shelves every 0.4 m inside the band.
    m = cat == name["office"]
    shelf = (np.abs(((v / 0.4) % 1.0) - 0.5) > 0.42) | (frac < 0.12)
    books = 0.5 + 0.5 * np.sin(2 * np.pi * 5.0 * x + 3.0 * np.floor(v / 0.4))
    out = np.where(m & band, np.where(shelf, 1.0 - contrast, 1.0 - contrast * books), out)
    # lab: small square tiles everywhere, a dark bench band with equipment boxes.
    m = cat == name["lab"]
    tile = ((np.abs(((u / 0.15) % 1.0) - 0.5) > 0.45) | (np.abs(((v / 0.15) % 1.0) - 0.5) > 0.45))
    box = band & (frac < 0.55)
    out = np.where(m, np.where(box, 1.0 - contrast, np.where(tile, 1.0 - 0.5 * contrast, 1.0)), out)
    # conference room: a bright whiteboard in the band on part of each period, chair backs below it.
    m = cat == name["conference_room"]
    board = band & (frac < 0.8)
    chair = (v > 0.45) & (v < 0.95) & (frac > 0.35) & (frac < 0.6)
    out = np.where(m, np.where(board, 1.0 + 0.5 * contrast, np.where(chair, 1.0 - contrast, 1.0)), out)
    # lounge: a long dark sofa band low down, a framed picture above it now and then.
    m = cat == name["lounge"]
    sofa = band & (frac < 0.7)
    pic = (v > 1.3) & (v < 1.9) & (frac > 0.2) & (frac < 0.45)
    out = np.where(m, np.where(sofa, 1.0 - contrast, np.where(pic, 1.0 - 0.8 * contrast * (0.5 + 0.5 * np.sin(20 * u)), 1.0)), out)
    # hallway: plain walls with a door (dark, with a frame) once per period.
    m = cat == name["hallway"]
    door = band & (frac < 0.25)
    frame = band & ((np.abs(frac - 0.0) < 0.02) | (np.abs(frac - 0.25) < 0.02))
    out = np.where(m, np.where(frame, 1.0 - contrast, np.where(door, 1.0 - 0.6 * contrast, 1.0)), out)
    # elevator lobby: tall brushed-metal panels with dark seams.
    m = cat == name["elevator_lobby"]
    seam = frac < 0.04
    brushed = 1.0 + 0.3 * contrast * np.sin(2 * np.pi * 40.0 * v)
    out = np.where(m, np.where(seam, 1.0 - contrast, brushed), out)
    return out


def _floor_pattern(cat: NDArray[np.int_], x: FloatArray, y: FloatArray, tile: FloatArray, contrast: FloatArray,
                   ceiling: bool) -> FloatArray:
    """Modulation of floor (carpet grain, tiles, planks) or ceiling (panels, lights) reflectance."""
    name = {c: i for i, c in enumerate(CATEGORIES)}
    fx, fy = (x / tile) % 1.0, (y / tile) % 1.0
    grid = (np.abs(fx - 0.5) > 0.46) | (np.abs(fy - 0.5) > 0.46)
    if ceiling:
        light = (np.abs(fx - 0.5) < 0.15) & (np.abs(fy - 0.5) < 0.3)
        lit = np.isin(cat, [name["hallway"], name["elevator_lobby"], name["lab"]])
        return np.where(light & lit, 1.6, np.where(grid, 0.8, 1.0))
    carpet = np.isin(cat, [name["office"], name["conference_room"]])
    planks = cat == name["lounge"]
    grain = 1.0 + 0.5 * contrast * np.sin(2 * np.pi * (x * 7.3 + y * 5.1)) * np.sin(2 * np.pi * (x * 3.7 - y * 6.7))
    plank = np.where(np.abs(fx - 0.5) > 0.44, 1.0 - contrast, 1.0)
    check = np.where((np.floor(x / tile) + np.floor(y / tile)) % 2 == 0, 1.0 + 0.3 * contrast, 1.0 - 0.3 * contrast)
    tiles = np.where(grid, 1.0 - contrast, 1.0)
    return np.where(carpet, grain, np.where(planks, plank, np.where(cat == name["elevator_lobby"], check, tiles)))


class CameraRenderer:
    """Renders ``(H, W, 3)`` ``uint8`` frames of one floor plan at given poses."""

    def __init__(self, floor: FloorPlan, camera: CameraModel | None = None, *, seed: int = 0) -> None:
        self.floor = floor
        self.cam = camera or CameraModel()
        styles = room_styles(floor, seed=seed)
        cat_index = {c: i for i, c in enumerate(CATEGORIES)}
        # Per room arrays, plus one "outside" entry (index -1 → last) for points off the plan.
        self._cat = np.array([cat_index[r.category] for r in floor.rooms] + [cat_index["hallway"]])
        self._rgb = np.array([[s.wall, s.floor, s.ceil] for s in styles] + [[(0.5,) * 3] * 3])
        self._period = np.array([s.period for s in styles] + [4.0])
        self._lo = np.array([s.band[0] for s in styles] + [0.0])
        self._hi = np.array([s.band[1] for s in styles] + [0.0])
        self._contrast = np.array([s.contrast for s in styles] + [0.0])
        self._tile = np.array([s.floor_period for s in styles] + [1.0])
        self._phase = np.array([s.phase for s in styles] + [0.0])

    def render(self, pose: FloatArray, rng: np.random.Generator) -> NDArray[np.uint8]:
        """The frame seen from the map-frame pose ``(x, y, theta)``."""
        cam, floor = self.cam, self.floor
        w, h, f = cam.width, cam.height, cam.focal
        x0, y0, th = (float(v) for v in pose)
        offs = np.arctan(((w / 2.0) - np.arange(w) - 0.5) / f)  # column 0 is the leftmost (largest angle)
        angles = th + offs
        r = cast_rays(floor.occupied, floor.resolution, np.array([[x0, y0]]), angles, max_range=cam.max_range)
        r = np.where(np.isfinite(r), r, cam.max_range)
        depth = np.maximum(r * np.cos(offs), 0.05)  # along the optical axis
        dx, dy = np.cos(angles), np.sin(angles)
        hx, hy = x0 + r * dx, y0 + r * dy
        wall_room = floor.region_at(np.column_stack([hx - 0.08 * dx, hy - 0.08 * dy]))
        rows = np.arange(h)[:, None] + 0.5 - h / 2.0  # > 0 below the horizon
        # Height of the wall point each pixel sees, and whether it is wall, floor or ceiling.
        v = cam.camera_height - rows * depth[None, :] / f
        kind = np.where(v < 0.0, _FLOOR, np.where(v > cam.wall_height, _CEIL, _WALL))
        # Floor / ceiling points: the ray through the pixel meets the plane at this range along the column.
        with np.errstate(divide="ignore"):
            plane_depth = np.where(kind == _FLOOR, cam.camera_height * f / np.maximum(rows, 1e-6),
                                   (cam.wall_height - cam.camera_height) * f / np.maximum(-rows, 1e-6))
        plane_r = np.minimum(plane_depth / np.cos(offs)[None, :], r[None, :])
        px, py = x0 + plane_r * dx[None, :], y0 + plane_r * dy[None, :]
        plane_room = floor.region_at(np.column_stack([px.ravel(), py.ravel()])).reshape(h, w)
        room = np.where(kind == _WALL, wall_room[None, :], plane_room)
        room = np.where(room < 0, len(self._cat) - 1, room)
        cat = self._cat[room]
        u = np.broadcast_to(hx + hy, (h, w)) + self._phase[room]
        mod_wall = _wall_pattern(cat, u, v, self._period[room], self._lo[room], self._hi[room], self._contrast[room])
        mod_floor = _floor_pattern(cat, px, py, self._tile[room], self._contrast[room], ceiling=False)
        mod_ceil = _floor_pattern(cat, px, py, self._tile[room], self._contrast[room], ceiling=True)
        mod = np.where(kind == _WALL, mod_wall, np.where(kind == _FLOOR, mod_floor, mod_ceil))
        rgb = self._rgb[room, kind]  # (h, w, 3)
        dist = np.where(kind == _WALL, depth[None, :], plane_depth)
        shade = 1.0 / (1.0 + FALLOFF * dist)
        img = rgb * (mod * shade)[..., None] + cam.noise_std * rng.standard_normal((h, w, 3))
        return (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
