"""A doorway is a gap in a wall (``regions.door_stay_wall``; beyond the paper).

The door-stay cut (:func:`mapping.filter.regions.door_stay_cut`) fires at every node just past a passage narrower than
``doorways.width`` (:meth:`mapping.filter.doorways.Passages.past_door`). The passage is the lateral clearance of one
scan, so a gap between two pieces of furniture inside a room is as narrow as a door, and on the real Freiburg 079 scans
many rooms are cut there (issue-19 notes, Session 21 fr079seg). A door is a gap in a wall: the obstacles on either side
of it are not of limited extent but go on, in one line through both jambs, away from the gap. This module reads that
from the scans of the nodes around the door at a particle's estimates: the door line is where the path's clearance is
narrowest (the jambs, the nearest obstacle points left and right of the path there), and each side must hold obstacle
points along that line, within ``_BAND`` of it, over at least ``_COVER`` of the ``door_stay_wall`` metres beyond its
jamb (in ``_BIN`` bins). A cabinet, a desk's legs or a chair is shorter or has holes; a wall seen from either side of
the door is not (docs/semantic-graph.md "Door-stay cut at a gap in a wall")."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from mapping.config import SemmapConfig
from mapping.geometry import transform_points

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.filter.shared_evidence import SharedEvidence

FloatArray = NDArray[np.float64]

_BACK = 6  # the nodes before the door whose scans make the local cloud (with the door's nodes and the newest)
_SLAB = 0.1  # metres; half-depth of the slab across the path in which the jambs are looked for
_STEP = 0.1  # metres; the step of the slab along the path
_REACH = 1.5  # metres; a jamb is an obstacle point at most this far to the side of the path
_BAND = 0.15  # metres; a wall point lies at most this far from the line through the two jambs
_BIN = 0.1  # metres; the bins along the wall
_COVER = 0.7  # the share of the bins beyond a jamb that must hold a wall point


def in_wall(p: Particle, newest: int, *, config: SemmapConfig, evidence: SharedEvidence) -> bool:
    """Whether the doorway ``newest`` lies just past (:meth:`Passages.past_door`) is a gap in a wall at ``p``'s
    estimates: the scans of the door's nodes and the ``_BACK`` nodes before it, in the world frame, hold a wall of at
    least ``regions.door_stay_wall`` metres on each side of the gap (:func:`walled_gap`)."""
    length = config.regions.door_stay_wall
    assert length is not None
    passages = evidence.similarity.passages
    first = newest - 1 if passages.passage(newest - 2) >= config.doorways.width else newest - 2  # the door's stretch
    nodes = range(max(0, first - _BACK), newest + 1)
    cloud = np.concatenate([transform_points(p.est[n], evidence.store.nodes[n].points) for n in nodes])
    return walled_gap(cloud, p.est[first, :2], p.est[newest, :2], length=length)


def walled_gap(cloud: FloatArray, a: FloatArray, b: FloatArray, *, length: float) -> bool:
    """Whether the path from ``a`` to ``b`` (world xy) goes through a gap in a wall of the obstacle points ``cloud``
    ``(m, 2)``: at the slab across the path (``±_SLAB`` along it, stepped by ``_STEP`` from ``a`` to ``b``) where the
    gap between the nearest points left and right (within ``_REACH``) is narrowest, each of those two jambs has
    obstacle points within ``_BAND`` of the line through both in at least ``_COVER`` of the ``_BIN`` bins over
    ``length`` metres beyond it, away from the gap. False when no slab has points on both sides."""
    found = jambs(cloud, a, b)
    if found is None:
        return False
    jl, jr = cloud[found[0]], cloud[found[1]]
    d = jl - jr
    d = d / max(float(np.hypot(*d)), 1e-9)
    return _wall_beyond(cloud, jl, d, length=length) and _wall_beyond(cloud, jr, -d, length=length)


def jambs(cloud: FloatArray, a: FloatArray, b: FloatArray) -> tuple[int, int] | None:
    """The door's two jambs on the path from ``a`` to ``b`` (world xy) among the obstacle points ``cloud`` ``(m, 2)``:
    the indices of the nearest points left and right of the path (within ``_REACH``) in the slab across it (``±_SLAB``
    along it, stepped by ``_STEP`` from ``a`` to ``b``) where they are closest together; None when no slab has points
    on both sides or ``a`` and ``b`` coincide."""
    seg = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
    span = float(np.hypot(*seg))
    if span < 1e-6 or len(cloud) == 0:
        return None
    t = seg / span
    n = np.array([-t[1], t[0]])
    rel = cloud - np.asarray(a, dtype=float)
    u, v = rel @ t, rel @ n
    best: tuple[float, int, int] | None = None
    for u0 in np.arange(0.0, span + 1e-9, _STEP):
        near = (np.abs(u - u0) <= _SLAB) & (np.abs(v) <= _REACH)
        left = np.flatnonzero(near & (v > 0.0))
        right = np.flatnonzero(near & (v < 0.0))
        if len(left) == 0 or len(right) == 0:
            continue
        jl, jr = int(left[np.argmin(v[left])]), int(right[np.argmax(v[right])])
        gap = float(v[jl] - v[jr])
        if best is None or gap < best[0]:
            best = (gap, jl, jr)
    return None if best is None else (best[1], best[2])


def _wall_beyond(cloud: FloatArray, jamb: FloatArray, out: FloatArray, *, length: float) -> bool:
    """Whether ``cloud`` holds points within ``_BAND`` of the line from ``jamb`` along the unit ``out`` in at least
    ``_COVER`` of the ``_BIN`` bins over ``[0, length]`` along it."""
    rel = cloud - jamb
    s = rel @ out
    off = np.abs(rel @ np.array([-out[1], out[0]]))
    on = (off <= _BAND) & (s >= 0.0) & (s < length)
    bins = max(1, int(round(length / _BIN)))
    held = np.unique(np.minimum((s[on] / _BIN).astype(np.int64), bins - 1))
    return len(held) >= _COVER * bins
