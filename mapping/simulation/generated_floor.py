"""Procedurally generated office floors (seeded): two parallel corridors joined by a connector
corridor at one end and an elevator lobby at the other, with rooms of the paper's six categories
behind doorways on both sides (the layout of a typical double-loaded office floor, cf. Stata S3/S6).
"""

from __future__ import annotations

import numpy as np

from mapping.simulation.floor_plan import Category, FloorPlan, build_floor

#: Width range (m) of a room along its corridor, by category.
_WIDTHS: dict[str, tuple[float, float]] = {
    "office": (3.0, 4.5),
    "conference_room": (5.0, 7.0),
    "lounge": (5.0, 8.0),
    "lab": (7.0, 11.0),
}
_WEIGHTS = {"office": 0.55, "conference_room": 0.15, "lounge": 0.12, "lab": 0.18}
_WALL = 0.15
_OUTER = 0.25
_MARGIN = 0.5


class _Canvas:
    """Occupancy + seed images drawn with metric rectangles (y up)."""

    def __init__(self, width_m: float, height_m: float, res: float) -> None:
        self.res = res
        self.h = int(round(height_m / res))
        self.w = int(round(width_m / res))
        self.occupied = np.ones((self.h, self.w), dtype=bool)
        self.seeds = np.full((self.h, self.w), -1, dtype=np.int32)

    def _slices(self, x0: float, x1: float, y0: float, y1: float) -> tuple[slice, slice]:
        r = self.res
        return (
            slice(int(round(self.h - y1 / r)), int(round(self.h - y0 / r))),
            slice(int(round(x0 / r)), int(round(x1 / r))),
        )

    def carve(self, x0: float, x1: float, y0: float, y1: float, seed: int | None = None) -> None:
        sl = self._slices(x0, x1, y0, y1)
        self.occupied[sl] = False
        if seed is not None:
            self.seeds[sl] = seed


def _room_sequence(total: float, cats: list[str], rng: np.random.Generator) -> list[tuple[str, float]]:
    """Split a band of length ``total`` into rooms, taking required categories from ``cats`` first."""
    out: list[tuple[str, float]] = []
    used = 0.0
    names = list(_WEIGHTS)
    p = np.array([_WEIGHTS[n] for n in names])
    while True:
        cat = cats.pop(0) if cats else str(rng.choice(names, p=p / p.sum()))
        lo, hi = _WIDTHS[cat]
        width = float(rng.uniform(lo, hi))
        rest = total - used - width - _WALL
        if rest < 2.8:
            # The last room absorbs what is left (too little for another room).
            width = total - used
            if width < lo * 0.8 and out:
                pc, pw = out.pop()
                width += pw + _WALL
                cat = pc
            out.append((cat, width))
            return out
        out.append((cat, width))
        used += width + _WALL


#: Width range (m) of the corridors (and of the connector along them) unless ``hall_width`` is given.
CORRIDOR_WIDTH: tuple[float, float] = (1.8, 2.4)


def generated_floor(
    *, seed: int = 0, resolution: float = 0.05, hall_width: tuple[float, float] | None = None,
) -> FloorPlan:
    """A seeded office floor with 3 hallway regions, 1 elevator lobby and rooms of the other categories.

    ``hall_width``: the corridors' width range (m) instead of :data:`CORRIDOR_WIDTH` (e.g. ``(6, 10)``: halls as
    wide as an open area, for the laser classifier's training; the floor is named ``generated-wide-<seed>``);
    ``None`` gives exactly the default floor (same draws)."""
    rng = np.random.default_rng(seed)
    length = float(rng.uniform(30.0, 42.0))
    cw = float(rng.uniform(*(hall_width or CORRIDOR_WIDTH)))
    d_a, d_b, d_c = (float(v) for v in rng.uniform([4.5, 5.0, 4.5], [6.5, 7.0, 6.5]))
    lobby_w = float(rng.uniform(3.5, 5.0))
    xs = _MARGIN + _OUTER
    xe = xs + length
    # Bands from the bottom: C, corridor 2, B, corridor 1, A.
    yc0 = _MARGIN + _OUTER
    yc1 = yc0 + d_c
    y2_0 = yc1 + _WALL
    y2_1 = y2_0 + cw
    yb0 = y2_1 + _WALL
    yb1 = yb0 + d_b
    y1_0 = yb1 + _WALL
    y1_1 = y1_0 + cw
    ya0 = y1_1 + _WALL
    ya1 = ya0 + d_a
    canvas = _Canvas(xe + _OUTER + _MARGIN, ya1 + _OUTER + _MARGIN, resolution)

    categories: list[Category] = []

    def new_region(cat: Category) -> int:
        categories.append(cat)
        return len(categories) - 1

    canvas.carve(xs, xe, y1_0, y1_1, new_region("hallway"))
    canvas.carve(xs, xe, y2_0, y2_1, new_region("hallway"))
    # The connector is open to both corridors: carve across the walls, seed only its own part.
    canvas.carve(xs, xs + cw, y2_1, y1_0)
    canvas.carve(xs, xs + cw, yb0, yb1, new_region("hallway"))
    lobby = new_region("elevator_lobby")
    canvas.carve(xe - lobby_w, xe, yb0, yb1, lobby)

    def door(x0: float, x1: float, wall_y0: float, wall_y1: float) -> None:
        dw = float(rng.uniform(0.9, 1.2))
        dx = float(rng.uniform(x0 + 0.3, max(x0 + 0.3, x1 - 0.3 - dw)))
        canvas.carve(dx, dx + dw, wall_y0, wall_y1)

    door(xe - lobby_w, xe, yb1, y1_0)
    door(xe - lobby_w, xe, y2_1, yb0)

    required = ["lab", "lounge", "conference_room"]
    rng.shuffle(required)
    bands = [
        # (x0, x1, y0, y1, door walls: list of (wall_y0, wall_y1))
        (xs, xe, ya0, ya1, [(y1_1, ya0)]),
        (xs + cw + _WALL, xe - lobby_w - _WALL, yb0, yb1, [(yb1, y1_0), (y2_1, yb0)]),
        (xs, xe, yc0, yc1, [(yc1, y2_0)]),
    ]
    for bi, (bx0, bx1, by0, by1, walls) in enumerate(bands):
        take = [required.pop()] if required and bi < 2 else []
        if bi == 2:
            take, required = required, []
        x = bx0
        for cat, width in _room_sequence(bx1 - bx0, take, rng):
            idx = new_region(cat)  # type: ignore[arg-type]
            canvas.carve(x, x + width, by0, by1, idx)
            wall = walls[int(rng.integers(len(walls)))]
            door(x, x + width, *wall)
            if width > 7.0:
                door(x, x + width, *wall)
            x += width + _WALL
    return build_floor(
        f"generated-{seed}" if hall_width is None else f"generated-wide-{seed}", canvas.occupied, canvas.seeds,
        categories, resolution=resolution,
        meta={"source": "generated", "seed": str(seed)}
        | ({} if hall_width is None else {"hall_width": f"{hall_width[0]:g}-{hall_width[1]:g}"}),
    )
