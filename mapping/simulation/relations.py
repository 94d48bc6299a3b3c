"""Geometric truth rules of the spatial relations the simulated guide uses (``docs/simulator.md``).

Notation: ``p`` and ``θ`` the robot's true position and heading when the words are said; ``c_X``
the centroid of region X; ``door(X, Y)`` the mean of X's pixels that 4-touch Y's pixels (the X side
of their opening); regions ``next_to`` each other share an opening of at least ``MIN_OPENING_PX``
pixel pairs. Every rule is a pure function of the floor plan and the pose, so a grounding can be
scored against it later.

=============  ==========================================================================
relation       true when
=============  ==========================================================================
next_to R L    R and L share an opening (a doorway, or an open boundary between regions)
near R L       R ≠ L and the gap between their pixels is ≤ ``NEAR_GAP`` (1 m): neighbours
               through a wall or an opening
down R L       L is a hallway, the robot is in L, R is next_to L, ``|door(R,L) − p| ≥ 4 m``
               and the straight segment p → door(R,L) stays on free pixels of L or R
at_end_of R L  L is a hallway of elongation ≥ 3, R is next_to L, and door(R,L) projects
               onto L's principal axis within ``END_MARGIN`` (2 m) of either end of L
across_from    R, L not hallways, both next_to one hallway H, outward door normals
R L            ``n_X = unit(door(X,H) − c_X)`` opposed (``n_R·n_L ≤ −0.7``), the doors at most
               6 m apart and at most 2 m apart along the hallway (across ``n_R``)
past R L       the robot is in hallway H, R and L next_to H, door(L,H) at least 1 m ahead
               (within 60° of θ), door(R,H) within 20° of the same bearing and ≥ 2 m further
between R A B  R, A, B distinct non-hallways, all next_to one hallway H; door(R,H) projects onto the segment
               door(A,H) → door(B,H) (≤ 20 m long) at fraction 0.15-0.85, ≤ 3 m off the line
in_front_of R  robot frame: R is not the robot's region, ``|c_R − p| ≤ 12 m`` and the bearing
               b of c_R relative to θ has ``|b| ≤ 30°``; behind: ``|b| ≥ 150°``;
               left_of: ``60° ≤ b ≤ 120°``; right_of: ``−120° ≤ b ≤ −60°``
=============  ==========================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from mapping.simulation.floor_plan import MIN_OPENING_PX, FloorPlan, adjacency_counts

NEAR_GAP = 1.0
DOWN_MIN = 4.0
END_MARGIN = 2.0
END_MIN_ELONGATION = 3.0
ACROSS_DOT = -0.7
ACROSS_MAX = 6.0
ACROSS_LATERAL = 2.0
PAST_AHEAD_DEG = 60.0
PAST_SPREAD_DEG = 20.0
PAST_FURTHER = 2.0
BETWEEN_RANGE = (0.15, 0.85)
BETWEEN_OFF = 3.0
BETWEEN_MAX = 20.0
ROBOT_RANGE = 12.0
ROBOT_SECTORS = {"in_front_of": (-30.0, 30.0), "left_of": (60.0, 120.0), "right_of": (-120.0, -60.0)}
BEHIND_DEG = 150.0

STATIC = ("next_to", "near", "at_end_of", "across_from", "between")
POSE = ("down", "past", "in_front_of", "behind", "left_of", "right_of")
ROBOT_FRAME = ("in_front_of", "behind", "left_of", "right_of")


@dataclass(frozen=True)
class Fact:
    """One true relation: ``referent`` REL ``landmarks`` (room indices; empty for robot-frame relations)."""

    relation: str
    referent: int
    landmarks: tuple[int, ...]


def _angle(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """Unsigned angle (degrees) between two 2-vectors."""
    c = float(np.dot(a, b) / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-12))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


class RegionGeometry:
    """Openings, door points and shape axes of a floor's rooms, and the truth rules above."""

    def __init__(self, floor: FloorPlan) -> None:
        self.floor = floor
        self.n = len(floor.rooms)
        counts = adjacency_counts(floor.room_index)
        self.next_to: set[tuple[int, int]] = set()
        for (a, b), c in counts.items():
            if c >= MIN_OPENING_PX:
                self.next_to |= {(a, b), (b, a)}
        self.neighbours = [sorted(j for (i, j) in self.next_to if i == k) for k in range(self.n)]
        self.doors = self._door_points()
        self.centroid = np.array([r.centroid for r in floor.rooms])
        self.hallways = [r.index for r in floor.rooms if r.category == "hallway"]

    def _door_points(self) -> dict[tuple[int, int], NDArray[np.float64]]:
        """``(i, j)`` → mean world position of i's pixels 4-adjacent to j (pairs that are next_to)."""
        ri = self.floor.room_index
        side: list[NDArray[np.int64]] = []
        other: list[NDArray[np.int64]] = []
        rows: list[NDArray[np.int64]] = []
        cols: list[NDArray[np.int64]] = []
        h, w = ri.shape
        for dr, dc in ((0, 1), (1, 0)):
            a = ri[: h - dr, : w - dc]
            b = ri[dr:, dc:]
            m = (a >= 0) & (b >= 0) & (a != b)
            r, c = np.nonzero(m)
            side += [a[m], b[m]]
            other += [b[m], a[m]]
            rows += [r, r + dr]
            cols += [c, c + dc]
        key = np.concatenate(side).astype(np.int64) * 100000 + np.concatenate(other)
        # One pixel touching a room from two sides is counted once.
        pix = np.concatenate(rows).astype(np.int64) * w + np.concatenate(cols)
        uniq = np.unique(np.column_stack([key, pix]), axis=0)
        keys, inv = np.unique(uniq[:, 0], return_inverse=True)
        xy = self.floor.pixel_to_world(uniq[:, 1] // w, uniq[:, 1] % w)
        cnt = np.bincount(inv)
        mx = np.bincount(inv, xy[:, 0]) / cnt
        my = np.bincount(inv, xy[:, 1]) / cnt
        out: dict[tuple[int, int], NDArray[np.float64]] = {}
        for k, x, y in zip(keys.tolist(), mx, my):
            pair = (k // 100000, k % 100000)
            if pair in self.next_to:
                out[pair] = np.array([x, y])
        return out

    def door(self, i: int, j: int) -> NDArray[np.float64]:
        return self.doors[(i, j)]

    @cached_property
    def near(self) -> set[tuple[int, int]]:
        """Ordered pairs whose pixel gap is ≤ NEAR_GAP (computed by a distance transform around each room)."""
        f = self.floor
        pad = int(math.ceil(NEAR_GAP / f.resolution)) + 1
        out: set[tuple[int, int]] = set()
        objects = ndimage.find_objects(f.room_index + 1, max_label=self.n)
        h, w = f.shape
        for i, sl in enumerate(objects):
            if sl is None:
                continue
            r0, r1 = max(0, sl[0].start - pad), min(h, sl[0].stop + pad)
            c0, c1 = max(0, sl[1].start - pad), min(w, sl[1].stop + pad)
            crop = f.room_index[r0:r1, c0:c1]
            d = ndimage.distance_transform_edt(crop != i) * f.resolution
            for j in np.unique(crop[(d <= NEAR_GAP) & (crop >= 0)]).tolist():
                if j != i:
                    out |= {(i, j), (j, i)}
        return out

    @cached_property
    def axes(self) -> dict[int, tuple[NDArray[np.float64], NDArray[np.float64], float, float]]:
        """Hallway → (centre, unit principal axis, min and max projection of its pixels)."""
        out = {}
        for k in self.hallways:
            rr, cc = np.nonzero(self.floor.room_index == k)
            xy = self.floor.pixel_to_world(rr, cc)
            centre = xy.mean(axis=0)
            _, vecs = np.linalg.eigh(np.cov((xy - centre).T))
            axis = vecs[:, -1]
            s = (xy - centre) @ axis
            out[k] = (centre, axis, float(s.min()), float(s.max()))
        return out

    # --- truth rules -----------------------------------------------------------------------------

    def segment_clear(self, a: NDArray[np.float64], b: NDArray[np.float64], allowed: tuple[int, ...]) -> bool:
        """Every point of segment a → b (0.05 m samples) lies in one of the ``allowed`` regions."""
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / 0.05)) + 1)
        pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        return bool(np.isin(self.floor.region_at(pts), allowed).all())

    def static_facts(self) -> list[Fact]:
        facts: list[Fact] = []
        for i, j in sorted(self.next_to):
            facts.append(Fact("next_to", i, (j,)))
        for i, j in sorted(self.near):
            facts.append(Fact("near", i, (j,)))
        for h_ in self.hallways:
            centre, axis, smin, smax = self.axes[h_]
            if self.floor.rooms[h_].elongation >= END_MIN_ELONGATION:
                for r in self.neighbours[h_]:
                    s = float((self.door(r, h_) - centre) @ axis)
                    if s >= smax - END_MARGIN or s <= smin + END_MARGIN:
                        facts.append(Fact("at_end_of", r, (h_,)))
            side = [r for r in self.neighbours[h_] if self.floor.rooms[r].category != "hallway"]
            for r in side:
                for l_ in side:
                    if r != l_ and self.across_from(r, l_, h_):
                        facts.append(Fact("across_from", r, (l_,)))
            for r in side:
                for ia, a in enumerate(side):
                    for b in side[ia + 1 :]:
                        if len({r, a, b}) == 3 and self.between(r, a, b, h_):
                            facts.append(Fact("between", r, (a, b)))
        return sorted(set(facts), key=lambda f: (f.relation, f.referent, f.landmarks))

    def across_from(self, r: int, l_: int, h_: int) -> bool:
        dr, dl = self.door(r, h_), self.door(l_, h_)
        nr = dr - self.centroid[r]
        nl = dl - self.centroid[l_]
        nr = nr / max(np.linalg.norm(nr), 1e-12)
        nl = nl / max(np.linalg.norm(nl), 1e-12)
        sep = dl - dr
        lateral = abs(float(sep[0] * nr[1] - sep[1] * nr[0]))
        return float(nr @ nl) <= ACROSS_DOT and float(np.linalg.norm(sep)) <= ACROSS_MAX and lateral <= ACROSS_LATERAL

    def between(self, r: int, a: int, b: int, h_: int) -> bool:
        da, db, d_r = self.door(a, h_), self.door(b, h_), self.door(r, h_)
        ab = db - da
        length = float(np.linalg.norm(ab))
        if length < 1e-6 or length > BETWEEN_MAX:
            return False
        s = float((d_r - da) @ ab) / length**2
        off = abs(float((d_r - da)[0] * ab[1] - (d_r - da)[1] * ab[0])) / length
        return BETWEEN_RANGE[0] <= s <= BETWEEN_RANGE[1] and off <= BETWEEN_OFF

    def pose_facts(self, pose: NDArray[np.float64]) -> list[Fact]:
        """Relations true at robot pose ``(x, y, θ)`` in the map frame."""
        p = pose[:2]
        cur = int(self.floor.region_at(p[None])[0])
        facts: list[Fact] = []
        if cur >= 0 and self.floor.rooms[cur].category == "hallway":
            for r in self.neighbours[cur]:
                d = self.door(r, cur)
                if np.linalg.norm(d - p) >= DOWN_MIN and self.segment_clear(p, d, (cur, r)):
                    facts.append(Fact("down", r, (cur,)))
            heading = np.array([math.cos(pose[2]), math.sin(pose[2])])
            for l_ in self.neighbours[cur]:
                vl = self.door(l_, cur) - p
                if np.linalg.norm(vl) < 1.0 or _angle(vl, heading) > PAST_AHEAD_DEG:
                    continue
                for r in self.neighbours[cur]:
                    vr = self.door(r, cur) - p
                    if (r != l_ and _angle(vl, vr) <= PAST_SPREAD_DEG
                            and np.linalg.norm(vr) >= np.linalg.norm(vl) + PAST_FURTHER):
                        facts.append(Fact("past", r, (l_,)))
        for r in range(self.n):
            if r == cur:
                continue
            v = self.centroid[r] - p
            if np.linalg.norm(v) > ROBOT_RANGE:
                continue
            b = math.degrees(float(np.arctan2(v[1], v[0])) - float(pose[2]))
            b = (b + 180.0) % 360.0 - 180.0
            if abs(b) >= BEHIND_DEG:
                facts.append(Fact("behind", r, ()))
            for rel, (lo, hi) in ROBOT_SECTORS.items():
                if lo <= b <= hi:
                    facts.append(Fact(rel, r, ()))
        return facts
