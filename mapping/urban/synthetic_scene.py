"""Procedural streets of distinct character and a ray-cast renderer of labels, depth and RGB.

A street is straight: x along it, y to the left, z up; the camera drives the right lane at 1.5 m
height looking along +x. Objects are planes: facades parallel to the street (buildings, fences,
hedges of trees), and camera-facing boards (tree crowns and trunks, poles, signs, cars, people,
bicyclists). Every pixel ray is intersected with the ground and each plane; the nearest hit wins,
so the label image, the depth (hence a disparity consistent with the stereo baseline) and the RGB
image come from one geometry. Class indices are the contract's default table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SKY, BUILDING, POLE, MARKING, ROAD, SIDEWALK, TREE, SIGN, FENCE, CAR, PERSON, BICYCLIST = range(12)
UNLABELLED = 255
CAMERA_HEIGHT = 1.5
LANE_OFFSET = -1.75  # right-hand traffic: the camera drives the right lane

# Base colours (RGB) of classes for the baseline's RGB frames; areas tint them.
_COLOURS = np.array(
    [[120, 170, 235], [150, 110, 90], [200, 200, 200], [240, 240, 240], [80, 80, 85], [170, 160, 150],
     [60, 130, 50], [230, 200, 40], [140, 120, 60], [180, 30, 40], [210, 160, 120], [60, 60, 200]],
    np.float32,
)  # fmt: skip


@dataclass(frozen=True)
class AreaStyle:
    """What makes an area recognisable: which objects stand where, how tall and how dense."""

    name: str
    road_half: float  # metres from the centre line to the kerb
    sidewalk: tuple[float, float]  # width left, right (0 = none)
    buildings: tuple[bool, bool]  # left, right
    building_height: tuple[float, float]
    building_setback: float
    building_gap: float  # probability of a gap after each facade
    trees: tuple[float, float]  # per-metre density left, right
    fences: tuple[bool, bool]
    cars: tuple[float, float]  # parked cars per metre, left, right
    poles: float  # per metre (each side)
    signs: float  # share of poles with a sign
    people: float  # per metre on the sidewalks
    bicyclists: float
    marking: bool
    tint: tuple[float, float, float]


AREA_STYLES: tuple[AreaStyle, ...] = (
    AreaStyle("downtown", 7.0, (4.0, 4.0), (True, True), (18.0, 32.0), 0.0, 0.05, (0.0, 0.0), (False, False),
              (0.08, 0.08), 0.04, 0.6, 0.06, 0.0, True, (1.0, 0.97, 0.95)),
    AreaStyle("residential", 4.0, (2.0, 2.0), (True, True), (5.0, 8.0), 6.0, 0.45, (0.05, 0.05), (True, True),
              (0.0, 0.1), 0.02, 0.1, 0.01, 0.005, False, (1.03, 1.0, 0.97)),
    AreaStyle("park", 3.5, (3.0, 0.0), (False, False), (0.0, 0.0), 0.0, 0.0, (0.12, 0.12), (False, False),
              (0.0, 0.0), 0.015, 0.2, 0.03, 0.02, True, (0.97, 1.03, 0.97)),
    AreaStyle("industrial", 5.0, (0.0, 0.0), (False, True), (7.0, 10.0), 14.0, 0.2, (0.0, 0.0), (True, True),
              (0.0, 0.0), 0.03, 0.5, 0.0, 0.0, True, (0.97, 0.97, 1.03)),
    AreaStyle("old_town", 3.0, (1.5, 3.0), (True, False), (10.0, 14.0), 0.0, 0.0, (0.0, 0.08), (False, False),
              (0.0, 0.05), 0.01, 0.3, 0.05, 0.01, False, (1.03, 0.97, 0.95)),
    AreaStyle("avenue", 6.0, (3.0, 3.0), (False, True), (12.0, 20.0), 2.0, 0.1, (0.1, 0.0), (False, False),
              (0.05, 0.0), 0.03, 0.3, 0.02, 0.01, True, (1.0, 1.0, 1.0)),
)  # fmt: skip


@dataclass(frozen=True)
class Facade:
    """Plane y = ``y`` spanning x in [x0, x1], z in [0, height]."""

    cls: int
    y: float
    x0: float
    x1: float
    height: float
    material: int


@dataclass(frozen=True)
class Board:
    """Camera-facing plane x = ``x``: rectangle y in [y0, y1], z in [z0, z1], or an ellipse in it."""

    cls: int
    x: float
    y0: float
    y1: float
    z0: float
    z1: float
    ellipse: bool
    material: int


@dataclass(frozen=True)
class Street:
    style: AreaStyle
    facades: list[Facade]
    boards: list[Board]
    length: float


def make_street(style: AreaStyle, length: float, rng: np.random.Generator) -> Street:
    """Objects of one street of ``style`` over ``length`` metres (plus the view distance beyond)."""
    facades: list[Facade] = []
    boards: list[Board] = []
    span = length + 90.0
    mat = lambda: int(rng.integers(0, 1 << 30))  # noqa: E731 - a material seeds an object's texture
    for side, sgn in ((0, 1.0), (1, -1.0)):
        kerb = style.road_half + style.sidewalk[side]
        if style.buildings[side]:
            x = -10.0
            while x < span:
                w = float(rng.uniform(8.0, 25.0))
                facades.append(Facade(BUILDING, sgn * (kerb + style.building_setback + 0.5), x, x + w,
                                      float(rng.uniform(*style.building_height)), mat()))  # fmt: skip
                x += w + (float(rng.uniform(5.0, 15.0)) if rng.random() < style.building_gap else 0.0)
        if style.fences[side]:
            facades.append(Facade(FENCE, sgn * (kerb + 0.3), -10.0, span, float(rng.uniform(1.2, 1.8)), mat()))
        for _ in range(rng.poisson(style.trees[side] * span)):
            x = float(rng.uniform(-10.0, span))
            y = sgn * (kerb + float(rng.uniform(0.5, 3.0)))
            r = float(rng.uniform(1.5, 3.0))
            top = float(rng.uniform(5.0, 9.0))
            boards.append(Board(TREE, x, y - 0.2, y + 0.2, 0.0, top - r, False, mat()))
            boards.append(Board(TREE, x - 0.01, y - r, y + r, top - 2 * r, top, True, mat()))
        for _ in range(rng.poisson(style.cars[side] * span)):
            x = float(rng.uniform(-10.0, span))
            y = sgn * (style.road_half - 1.1)
            boards.append(Board(CAR, x, y - 0.9, y + 0.9, 0.0, float(rng.uniform(1.4, 1.8)), False, mat()))
        for _ in range(rng.poisson(style.poles * span)):
            x = float(rng.uniform(-10.0, span))
            y = sgn * (style.road_half + 0.4)
            boards.append(Board(POLE, x, y - 0.12, y + 0.12, 0.0, float(rng.uniform(5.0, 8.0)), False, mat()))
            if rng.random() < style.signs:
                boards.append(Board(SIGN, x - 0.05, y - 0.45, y + 0.45, 2.2, 3.1, False, mat()))
        walk = style.sidewalk[side]
        if walk > 0:
            for cls, rate, width in ((PERSON, style.people, 0.5), (BICYCLIST, style.bicyclists, 0.7)):
                for _ in range(rng.poisson(rate * span)):
                    x = float(rng.uniform(-10.0, span))
                    y = sgn * (style.road_half + float(rng.uniform(0.3, walk)))
                    boards.append(Board(cls, x, y - width / 2, y + width / 2, 0.0, float(rng.uniform(1.6, 1.9)),
                                        False, mat()))  # fmt: skip
    return Street(style, facades, boards, length)


@dataclass(frozen=True)
class PinholeRig:
    width: int
    height: int
    fx: float
    baseline: float = 0.12

    @property
    def cx(self) -> float:
        return self.width / 2.0

    @property
    def cy(self) -> float:
        return self.height / 2.0


def rig_for(width: int, height: int, *, hfov_deg: float = 90.0, baseline: float = 0.12) -> PinholeRig:
    return PinholeRig(width, height, width / 2.0 / np.tan(np.radians(hfov_deg) / 2.0), baseline)


def _pattern(a: np.ndarray, b: np.ndarray, material: np.ndarray) -> np.ndarray:
    """Texture in [0.55, 1.0] from surface coordinates: a per-material window grid / stripes."""
    pa = 1.0 + (material % 7) * 0.35
    pb = 1.0 + (material // 7 % 5) * 0.4
    grid = ((np.floor(a / pa) + np.floor(b / pb)) % 2).astype(np.float32)
    return 0.55 + 0.3 * grid + 0.15 * (np.sin(a * 2.7 + material % 11) > 0)


def render(
    street: Street,
    s: float,
    rig: PinholeRig,
    *,
    lateral: float = 0.0,
    rgb: bool = False,
    light: tuple[float, float, float] = (1.0, 1.0, 1.0),
    max_range: float = 200.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(labels uint8 (H, W), depth float32 metres along the optical axis, inf for sky, RGB or None)
    seen from distance ``s`` along the street; ``lateral`` shifts the camera (the right camera: −B);
    ``light`` scales the RGB channels (time of day of a visit)."""
    h, w = rig.height, rig.width
    u = np.arange(w, dtype=np.float32)
    v = np.arange(h, dtype=np.float32)
    left_dir = -(u - rig.cx) / rig.fx  # lateral metres per metre forward, per column
    up_dir = -(v - rig.cy) / rig.fx  # square pixels: fy = fx
    y_cam = LANE_OFFSET + lateral
    labels = np.full((h, w), SKY, np.uint8)
    depth = np.full((h, w), np.inf, np.float32)
    tex_a = np.zeros((h, w), np.float32)
    tex_b = np.zeros((h, w), np.float32)
    material = np.zeros((h, w), np.int64)
    # Ground z = 0: t = height / -up (rows below the horizon).
    below = up_dir < -1e-6
    t_g = np.where(below, CAMERA_HEIGHT / np.maximum(-up_dir, 1e-6), 1e9)[:, None] * np.ones((1, w), np.float32)
    yg = y_cam + t_g * left_dir[None, :]
    xg = s + t_g
    ay = np.abs(yg)
    st = street.style
    gl = np.full((h, w), UNLABELLED, np.uint8)
    walk = np.where(yg > 0, st.sidewalk[0], st.sidewalk[1])
    gl[ay < st.road_half + walk] = SIDEWALK
    gl[ay < st.road_half] = ROAD
    if st.marking:
        gl[(ay < 0.12) & ((xg % 6.0) < 3.0)] = MARKING
    ground = t_g < max_range
    labels[ground] = gl[ground]
    depth[ground] = t_g[ground]
    tex_a[ground], tex_b[ground] = xg[ground], yg[ground]
    material[ground] = 1000 + gl[ground].astype(np.int64)
    for f in street.facades:
        dy = f.y - y_cam
        with np.errstate(divide="ignore", invalid="ignore"):
            t = dy / left_dir  # per column
        ok_col = (t > 0.5) & (t < max_range) & (s + t >= f.x0) & (s + t <= f.x1)
        if not ok_col.any():
            continue
        cols = np.nonzero(ok_col)[0]
        tc = t[cols][None, :]
        z = CAMERA_HEIGHT + tc * up_dir[:, None]
        hit = (z >= 0.0) & (z <= f.height) & (tc < depth[:, cols])
        rr, kk = np.nonzero(hit)
        cc = cols[kk]
        labels[rr, cc] = f.cls
        depth[rr, cc] = t[cc]
        tex_a[rr, cc], tex_b[rr, cc], material[rr, cc] = s + t[cc], z[rr, kk], f.material
    for b in street.boards:
        t = b.x - s
        if t <= 0.5 or t > max_range:
            continue
        # Board rectangle -> pixel box: y = y_cam + t·left(u), z = h + t·up(v).
        u0 = rig.cx - (b.y1 - y_cam) / t * rig.fx
        u1 = rig.cx - (b.y0 - y_cam) / t * rig.fx
        v0 = rig.cy - (b.z1 - CAMERA_HEIGHT) / t * rig.fx
        v1 = rig.cy - (b.z0 - CAMERA_HEIGHT) / t * rig.fx
        c0, c1 = max(int(np.floor(u0)), 0), min(int(np.ceil(u1)), w)
        r0, r1 = max(int(np.floor(v0)), 0), min(int(np.ceil(v1)), h)
        if c0 >= c1 or r0 >= r1:
            continue
        yy = y_cam + t * left_dir[c0:c1][None, :]
        zz = CAMERA_HEIGHT + t * up_dir[r0:r1][:, None]
        inside = (yy >= b.y0) & (yy <= b.y1) & (zz >= b.z0) & (zz <= b.z1)
        if b.ellipse:
            ey = (yy - (b.y0 + b.y1) / 2) / ((b.y1 - b.y0) / 2)
            ez = (zz - (b.z0 + b.z1) / 2) / ((b.z1 - b.z0) / 2)
            inside &= ey**2 + ez**2 <= 1.0
        inside &= t < depth[r0:r1, c0:c1]
        rr, cc = np.nonzero(inside)
        rr += r0
        cc += c0
        labels[rr, cc] = b.cls
        depth[rr, cc] = t
        tex_a[rr, cc] = y_cam + t * left_dir[cc]
        tex_b[rr, cc] = CAMERA_HEIGHT + t * up_dir[rr]
        material[rr, cc] = b.material
    image = None
    if rgb:
        base = _COLOURS[np.minimum(labels, 11)] * np.asarray(st.tint, np.float32) * np.asarray(light, np.float32)
        base[labels == UNLABELLED] = (90, 140, 70)  # verges: grass
        shade = _pattern(tex_a, tex_b, material)
        shade[labels == SKY] = 1.0
        image = np.clip(base * shade[..., None], 0, 255).astype(np.uint8)
    return labels, depth, image
