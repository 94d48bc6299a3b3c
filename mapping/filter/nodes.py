"""Topology nodes: one at the first scan after every metre of travel (ICRA 2014 §IV-A).

A node carries its scan, the scan's time ``t`` (the contract's node time) and the base pose
interpolated from odometry at ``t``. Travel is measured along the odometry path (translation
only; turning on the spot does not make nodes, as in the paper's 1 m spacing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mapping.events import ScanEvent

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Node:
    """One topology node: ``id``, time ``t``, odometry pose ``odom`` (3,), scan points in the base frame (m, 2)."""

    id: int
    t: float
    odom: FloatArray
    points: FloatArray
    scan: ScanEvent = field(repr=False)


@dataclass(frozen=True)
class PosedScan:
    """Any scan of the tour with its interpolated odometry pose and the node it belongs to (the latest node)."""

    t: float
    odom: FloatArray
    points: FloatArray
    node: int
    laser_origin: FloatArray  # (2,) the laser in the base frame


class NodeBuilder:
    """Turns posed scans into nodes every ``spacing`` metres of odometry travel."""

    def __init__(self, *, spacing: float = 1.0) -> None:
        self.spacing = spacing
        self._travelled = 0.0
        self._last_pose: FloatArray | None = None
        self._next_id = 0

    def push(self, scan: ScanEvent, odom: FloatArray) -> tuple[Node | None, PosedScan]:
        """Feed one scan with its base pose; returns the new node (or ``None``) and the posed scan."""
        if self._last_pose is not None:
            self._travelled += math.hypot(odom[0] - self._last_pose[0], odom[1] - self._last_pose[1])
        self._last_pose = odom
        pts = scan.points()
        node: Node | None = None
        if self._next_id == 0 or self._travelled >= self.spacing:
            node = Node(id=self._next_id, t=float(scan.t), odom=np.asarray(odom, dtype=float), points=pts, scan=scan)
            self._next_id += 1
            self._travelled = 0.0
        posed = PosedScan(
            t=float(scan.t), odom=np.asarray(odom, dtype=float), points=pts, node=self._next_id - 1,
            laser_origin=np.asarray(scan.laser_pose[:2], dtype=float),
        )
        return node, posed
