"""Laser odometry for the node chain (``nodes.scan_odometry``, issue 18): the edge guess between two nodes from
every scan the robot took between them, not from the wheels alone.

Each scan that moved far enough since the last registered one (a motion filter, as GMapping's ``linearUpdate`` /
``angularUpdate`` and Cartographer's ``motion_filter`` do) is registered by ICP to a small rolling cloud of the
last few registered scans, starting from its wheel-odometry increment. Consecutive scans are centimetres apart
and overlap almost wholly, so these matches are reliable where a node-to-node match over a metre is not. A match
that fails, or lands farther than ``nodes.scan_odometry_max_shift_m`` / ``scan_odometry_max_turn_deg`` from the
wheel increment, gives way to that increment (over a step of centimetres the wheels are right to a centimetre or
two; a match that slides farther along a long, featureless wall is the matcher's fault), except that with
``nodes.scan_odometry_slip_deg`` a partial match turned well away from the wheels keeps its rotation (a wheel
slip, :mod:`mapping.filter.wheel_slip`; with ``scan_odometry_slip_oscillating`` / ``scan_odometry_slip_max_turn_deg``
also a match refused for running out of ICP iterations or for a turn beyond the bound while driving,
:mod:`mapping.filter.refused_slip`); a degenerate one (a corridor) keeps its rotation and cross-corridor axis and takes the
along-corridor axis from the wheels (:func:`~mapping.filter.scan_matching.fuse_with_prior`). The poses so
tracked, composed between two nodes' scans, are the node edge's guess, which the consecutive node-to-node match
refines (:meth:`mapping.filter.node_store.NodeStore.add_node`).

Beyond the paper, whose edges are wheel odometry: real wheel odometry turns a few degrees per metre wrong
(Intel), and a node-to-node match that fails falls back to it, so the chain drifts in heading between closures.
"""

from __future__ import annotations

import math
from collections import deque
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from mapping.config import NodeConfig, SemmapConfig
from mapping.filter.pose_graph import odometry_sigmas
from mapping.filter.scan_matching import (
    ScanMatchResult,
    fuse_with_prior,
    match_scans,
    prepare_reference,
    without_weak_axis,
)
from mapping.filter.refused_slip import refused_slip_heading
from mapping.filter.wheel_slip import wheel_slip_heading
from mapping.geometry import between, compose, relative_xy, transform_points, wrap_angle

FloatArray = NDArray[np.float64]


class ScanOdometry:
    """The tracked pose of every registered scan in one odometry frame of its own (the first scan at the origin)."""

    def __init__(self, config: SemmapConfig) -> None:
        self.config = config
        nc = config.nodes
        self._cloud: deque[FloatArray] = deque(maxlen=nc.scan_odometry_window)  # scans in the odometry frame
        self._ref = None  # the cloud prepared for matching, rebuilt after each registered scan
        self._pose: FloatArray | None = None  # odometry-frame pose of the last registered scan
        self._odom: FloatArray | None = None  # its wheel-odometry pose
        self._node_poses: dict[int, FloatArray] = {}
        need = nc.scan_odometry_min_fitness
        if nc.scan_odometry_slip_deg is not None:  # _match's slip test sees the matches short of ``need`` too
            need = min(need, nc.scan_odometry_slip_min_fitness)
        update: dict[str, object] = {"correlative": "off", "min_conditioning": 0.0, "min_fitness": need}
        if nc.scan_odometry_tolerance is not None:
            update |= {"translation_tolerance": nc.scan_odometry_tolerance,
                       "rotation_tolerance": nc.scan_odometry_tolerance}
        self._match_config = config.scan_match.model_copy(update=update)
        self.registered = 0  # scans registered (their match kept)
        self.fallbacks = 0  # scans whose match was refused (the wheel increment kept)
        self.slips = 0  # registered scans that kept a partial match's heading (nodes.scan_odometry_slip_deg)
        # fallbacks whose match was refused outright (unconverged or beyond the bounds), not only short of the
        # inlier share: what nodes.register_consecutive_on_refusal counts between two nodes
        self.refusals = 0
        self._refused = False  # the last _match refused its ICP result outright
        self.last_match: ScanMatchResult | None = None  # the last scan's ICP result, whatever its verdict

    def push(self, points: FloatArray, odom: FloatArray, *, force: bool = False) -> FloatArray | None:
        """Feed one scan (``(m, 2)`` base-frame points) with its wheel-odometry pose; returns its tracked pose, or
        ``None`` when the motion filter skips it (moved less than ``nodes.scan_odometry_step_m`` and turned less
        than ``scan_odometry_step_deg`` since the last registered scan; ``force`` registers it regardless)."""
        odom = np.asarray(odom, dtype=float).reshape(3)
        if self._pose is None or self._odom is None:
            self._pose, self._odom = np.zeros(3), odom
            self._add_to_cloud(points)
            return self._pose.copy()
        # 1. Motion filter: the wheel increment since the last registered scan.
        if not force and not _moved(self._odom, odom, self.config.nodes):
            return None
        increment = between(self._odom, odom)
        # 2. ICP to the rolling cloud from the wheel increment; the increment where the match is refused. (Leaving
        # such a scan out and matching the next one to the same cloud was worse on Intel and fr-clinic alike: the
        # increments grow and more matches fail.)
        guess = compose(self._pose, increment)
        self._refused = False
        pose = self._match(points, guess, increment)
        if pose is None:
            pose = guess
            self.fallbacks += 1
            self.refusals += self._refused
        else:
            self.registered += 1
        # 3. The scan joins the cloud at its tracked pose.
        self._pose, self._odom = pose, odom
        self._add_to_cloud(points)
        return pose.copy()

    def add_node(self, node_id: int, points: FloatArray, odom: FloatArray) -> FloatArray:
        """Register node ``node_id``'s own scan (always, past the motion filter) and return the guess of its edge:
        its tracked pose in node ``node_id - 1``'s (zero for the first node pushed)."""
        pose = self.push(points, odom, force=True)
        assert pose is not None
        self._node_poses = {k: v for k, v in self._node_poses.items() if k >= node_id - 1}
        self._node_poses[node_id] = pose
        prev = self._node_poses.get(node_id - 1)
        return np.zeros(3) if prev is None else between(prev, pose)

    def node_pose(self, node_id: int) -> FloatArray | None:
        """Node ``node_id``'s tracked pose in the odometry frame (the last two nodes are held), else None."""
        pose = self._node_poses.get(node_id)
        return None if pose is None else pose.copy()

    @property
    def last_tracked(self) -> tuple[FloatArray, FloatArray] | None:
        """The last tracked scan's pose in the odometry frame and its wheel-odometry pose (None before the first)."""
        return None if self._pose is None or self._odom is None else (self._pose.copy(), self._odom.copy())

    def _match(self, points: FloatArray, guess: FloatArray, increment: FloatArray) -> FloatArray | None:
        """The scan's pose in the odometry frame: its ICP match to the cloud from ``guess``, fused with the wheel
        increment when degenerate; ``None`` when the match fails or lands beyond the bounds."""
        sm = self.config.scan_match
        if self._ref is None or len(points) < sm.min_points:
            return None
        nc = self.config.nodes
        res = self.last_match = match_scans(self._ref, self._thinned(points), initial=guess, config=self._match_config)
        d = between(guess, res.pose)
        far = math.hypot(d[0], d[1]) > nc.scan_odometry_max_shift_m or abs(float(wrap_angle(d[2]))) > math.radians(
            nc.scan_odometry_max_turn_deg)
        if not res.converged or far:  # refused; with the refused-slip options some keep their heading
            self._refused = True
            slipped = refused_slip_heading(res, guess, increment, config=self.config)
            self.slips += slipped is not None
            return slipped
        if res.fitness < nc.scan_odometry_min_fitness:
            slipped = wheel_slip_heading(res.pose, guess, config=self.config)
            self.slips += slipped is not None
            return slipped
        if res.conditioning >= sm.min_conditioning:
            return np.asarray(res.pose, dtype=float)
        # A corridor: the along-axis from the wheels, the rest from the walls (as a degenerate node match).
        sigmas = odometry_sigmas(increment, config=self.config.pose_graph)
        pose, _ = fuse_with_prior(res.pose, without_weak_axis(res.information), guess, sigmas)
        return pose

    @property
    def cloud_size(self) -> int:
        """Points in the rolling cloud the next scan is matched against (0 before the first registered scan)."""
        return 0 if self._ref is None else len(self._ref.points)

    def _thinned(self, points: FloatArray) -> FloatArray:
        """The points of a scan the ICP registers: ``nodes.scan_odometry_points`` of them, evenly spaced."""
        return points[_pick(len(points), self.config.nodes.scan_odometry_points)]

    def _add_to_cloud(self, points: FloatArray) -> None:
        assert self._pose is not None
        if len(points) == 0:
            return
        self._cloud.append(transform_points(self._pose, points))
        cloud = np.concatenate(list(self._cloud))
        voxel = self.config.nodes.scan_odometry_voxel_m
        self._ref = prepare_reference(cloud if voxel <= 0 else voxel_means(cloud, voxel), config=self.config.scan_match)


def _moved(a: FloatArray, b: FloatArray, nc: NodeConfig) -> bool:
    """Whether the wheel increment ``between(a, b)`` reaches the motion filter's step (``nodes.scan_odometry_step_m``
    or ``scan_odometry_step_deg``): :func:`~mapping.geometry.between`'s float64 operations on scalars, bit for bit
    (every scan passes the filter, most are skipped; the array version costs ten times as much)."""
    x, y = relative_xy(a, b)
    a2, b2 = np.float64(a[2]), np.float64(b[2])
    ith = (-a2 + np.pi) % (2.0 * np.pi) - np.pi  # inverse(a)'s heading
    th = (ith + b2 + np.pi) % (2.0 * np.pi) - np.pi  # compose(inverse(a), b)'s
    turn = abs(float((th + np.pi) % (2.0 * np.pi) - np.pi))
    return not (math.hypot(x, y) < nc.scan_odometry_step_m and turn < math.radians(nc.scan_odometry_step_deg))


@lru_cache(maxsize=64)
def _pick(m: int, n: int) -> NDArray[np.intp]:
    """Rows of :func:`mapping.filter.weights.subsample` (``n`` evenly spaced of ``m``), made once per scan size."""
    idx = np.arange(m) if m <= n else np.linspace(0, m - 1, n).round().astype(int)
    idx.flags.writeable = False  # shared by every call
    return idx


def voxel_means(points: FloatArray, size: float) -> FloatArray:
    """``points`` ``(n, 2)`` reduced to the mean of those in each ``size`` × ``size`` cell of a grid at the origin,
    one row per occupied cell (``nodes.scan_odometry_voxel_m``)."""
    if len(points) == 0:
        return points
    cells = np.floor(points / size).astype(np.int64)
    cells -= cells.min(axis=0)
    key = cells[:, 0] * (int(cells[:, 1].max()) + 1) + cells[:, 1]
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    sums = np.column_stack([np.bincount(inverse, weights=points[:, i], minlength=len(counts)) for i in (0, 1)])
    return sums / counts[:, None]
