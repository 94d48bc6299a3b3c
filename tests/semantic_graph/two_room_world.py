"""Small exact worlds for the semantic-graph filter: rooms joined by doors, driven along waypoints."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from mapping.events import AnyEvent, OdometryEvent, ScanEvent
from mapping.geometry import between, compose
from mapping.simulation.raycast import cast_rays

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.semantic_graph import SemanticGraphMapper

RES = 0.05


def walled(width_m: float, height_m: float, walls: list[tuple[float, float, float, float]]) -> np.ndarray:
    """An occupancy grid ``height_m`` x ``width_m`` (rows = y from the top, :data:`RES` a cell) with each wall
    ``(x0, y0, x1, y1)`` drawn two cells thick."""
    occ = np.zeros((int(height_m / RES), int(width_m / RES)), dtype=bool)
    h = occ.shape[0]
    for x0, y0, x1, y1 in walls:
        r0, r1 = sorted((h - int(y1 / RES) - 1, h - int(y0 / RES) - 1))
        c0, c1 = sorted((int(x0 / RES), int(x1 / RES)))
        occ[r0 : r1 + 2, c0 : c1 + 2] = True
    return occ


def two_rooms() -> tuple[np.ndarray, dict[str, tuple[float, float, float, float]]]:
    """Two 6 m x 5 m rooms side by side (x in [0.5, 6.5] and [6.6, 12.6]), joined by a 1 m door at y = 3."""
    occ = walled(13.1, 6.0, [
        (0.4, 0.4, 12.7, 0.4), (0.4, 5.6, 12.7, 5.6), (0.4, 0.4, 0.4, 5.6), (12.7, 0.4, 12.7, 5.6),
        (6.5, 0.4, 6.5, 2.5), (6.5, 3.5, 6.5, 5.6),  # the shared wall, with a door between y = 2.5 and 3.5
        # Furniture-like clutter so the rooms are not perfect boxes (and not mirror images of each other).
        (2.0, 4.2, 3.0, 4.3), (9.5, 1.2, 9.6, 2.0), (11.0, 4.5, 12.0, 4.6),
    ])
    rooms = {"A": (0.5, 0.5, 6.4, 5.5), "B": (6.6, 0.5, 12.6, 5.5)}
    return occ, rooms


def drive(
    occ: np.ndarray, waypoints: list[tuple[float, float]], *, seed: int = 0, speed: float = 0.5, rate: float = 5.0,
    max_range: float = 30.0,
) -> tuple[list[AnyEvent], np.ndarray, np.ndarray]:
    """Events (odometry + 181-beam scans of ``max_range`` metres) along straight legs between waypoints; returns
    events, times, true poses."""
    rng = np.random.default_rng(seed)
    poses = []
    for (x0, y0), (x1, y1) in zip(waypoints, waypoints[1:]):
        heading = math.atan2(y1 - y0, x1 - x0)
        if poses:  # turn on the spot towards the next leg
            last = poses[-1][2]
            d = (heading - last + math.pi) % (2 * math.pi) - math.pi
            for s in np.linspace(0, 1, max(2, int(abs(d) / 0.3)))[1:]:
                poses.append((x0, y0, last + s * d))
        n = max(2, int(math.hypot(x1 - x0, y1 - y0) / (speed / rate)))
        for s in np.linspace(0, 1, n, endpoint=False):
            poses.append((x0 + s * (x1 - x0), y0 + s * (y1 - y0), heading))
    truth = np.array(poses)
    t = np.arange(len(truth)) / rate
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    events: list[AnyEvent] = []
    odom = truth[0].copy()
    for k in range(len(truth)):
        if k:
            rel = between(truth[k - 1], truth[k])
            noisy = rel + rng.normal(0.0, [0.01 * abs(rel[0]) + 1e-4, 0.005 * abs(rel[0]) + 1e-4, 0.01 * abs(rel[2]) + 1e-4])
            odom = compose(odom, noisy)
        events.append(OdometryEvent(t=float(t[k]), x=float(odom[0]), y=float(odom[1]), theta=float(odom[2])))
        r = cast_rays(occ, RES, truth[k, :2], truth[k, 2] + angles, max_range=max_range)
        r = r + rng.normal(0.0, 0.01, r.size)
        events.append(
            ScanEvent(
                t=float(t[k]) + 1e-3, angle_min=-math.pi / 2, angle_increment=math.pi / 180, range_min=0.05,
                range_max=max_range, ranges=np.where(np.isfinite(r), r, np.inf),
            )
        )
    return events, t, truth


# Room A, room B through the door, back into A along the first visit's path (the merge tests' revisit run).
REVISIT_PATH = [(1.5, 1.5), (4, 3), (5.5, 3), (8, 3), (11.5, 2.5), (11.5, 4.5), (8.5, 4.5), (8, 3), (4, 3), (1.5, 2.0),
                (1.5, 4.5), (4.5, 4.5)]


def merged_back(mapper: "SemanticGraphMapper", t: np.ndarray, truth: np.ndarray, room_a_x: float) -> list["Particle"]:
    """The particles that merged room A's second visit (nodes with true x below ``room_a_x`` in the run's second
    half) into its first: both visits' nodes lie mostly in one region, and the particle made a merge."""
    x = truth[np.clip(np.searchsorted(t, np.array([n.t for n in mapper.nodes])), 0, len(t) - 1), 0]
    a = np.flatnonzero(x < room_a_x)
    first, again = a[a < len(x) // 2], a[a >= len(x) // 2]

    def majority(p: "Particle", nodes: np.ndarray) -> int:
        values, counts = np.unique([p.topology.region_of[n] for n in nodes], return_counts=True)
        return int(values[np.argmax(counts)])

    return [p for p in mapper.particles if p.merges > 0 and majority(p, first) == majority(p, again)]
