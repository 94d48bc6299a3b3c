"""A doorway is the only way through (``regions.door_stay_closure``; beyond the paper).

The door-stay cut (:func:`mapping.filter.regions.door_stay_cut`) fires past every passage narrower than
``doorways.width``, and a gap between two pieces of furniture inside a room is as narrow as a door (issue-19 notes,
Session 21 fr079seg). Through a door the free space on the room's side is reached only through the gap; past a gap
between furniture it is also reached around the furniture. This module builds the local free-space grid of the
scans of the door's nodes and the ``_BACK`` nodes before it at a particle's estimates (a cell is free where a beam
passed it and no beam ended in it; the beams start at the node's base position, not the laser's offset origin),
closes the gap (the cells within ``_RES`` of the segment between the two jambs of
:func:`mapping.filter.door_walls.jambs`, prolonged by ``_PROLONG`` beyond each so the closure meets the wall), and
calls the passage a door when the node before the door and the newest node are then in different 4-connected
components of the free cells within ``regions.door_stay_closure`` metres of the door (docs/semantic-graph.md
"Door-stay cut where the doorway is the only way through").
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from mapping.config import SemmapConfig
from mapping.filter.door_walls import jambs
from mapping.geometry import transform_points

if TYPE_CHECKING:
    from mapping.filter.particle import Particle
    from mapping.filter.shared_evidence import SharedEvidence

FloatArray = NDArray[np.float64]

_BACK = 6  # the nodes before the door whose scans make the local grid (with the door's nodes and the newest)
_RES = 0.1  # metres; the grid's cells
_SAMPLE = 0.05  # metres; the step of the samples along each beam
_PROLONG = 0.3  # metres; the closure goes on this far beyond each jamb


def closes_off(p: Particle, newest: int, *, config: SemmapConfig, evidence: SharedEvidence) -> bool:
    """Whether closing the doorway ``newest`` lies just past (:meth:`Passages.past_door`) separates the node before
    the door from ``newest`` in the free space within ``regions.door_stay_closure`` metres of the door, at ``p``'s
    estimates (:func:`separated`)."""
    radius = config.regions.door_stay_closure
    assert radius is not None
    passages = evidence.similarity.passages
    first = newest - 1 if passages.passage(newest - 2) >= config.doorways.width else newest - 2  # the door's stretch
    nodes = range(max(0, first - _BACK), newest + 1)
    scans = [(p.est[n, :2], transform_points(p.est[n], evidence.store.nodes[n].points)) for n in nodes]
    return separated(scans, p.est[first, :2], p.est[newest, :2], radius=radius)


def separated(scans: list[tuple[FloatArray, FloatArray]], a: FloatArray, b: FloatArray, *, radius: float) -> bool:
    """Whether ``a`` (before the door) and ``b`` (past it) are in different 4-connected components of the free cells
    within ``radius`` of their midpoint once the gap between the jambs on the path from ``a`` to ``b`` is closed;
    ``scans`` are (beam origin (2,), endpoints (m, 2)) in the world frame. False without jambs or when ``a`` or ``b``
    is in no free cell."""
    cloud = np.concatenate([pts for _, pts in scans]) if scans else np.zeros((0, 2))
    found = jambs(cloud, a, b)
    if found is None:
        return False
    centre = 0.5 * (np.asarray(a, dtype=float) + np.asarray(b, dtype=float))
    lo = centre - radius
    size = int(np.ceil(2.0 * radius / _RES))
    free = np.zeros((size, size), dtype=bool)
    hit = np.zeros((size, size), dtype=bool)
    for origin, pts in scans:
        d = pts - origin
        length = np.hypot(d[:, 0], d[:, 1])
        steps = np.arange(0.0, 2.0 * radius + np.max(np.hypot(*(origin - centre)), initial=0.0), _SAMPLE)
        keep = steps[None, :] < (length[:, None] - _RES)
        unit = d / np.maximum(length, 1e-9)[:, None]
        xy = origin[None, None, :] + unit[:, None, :] * steps[None, :, None]
        _mark(free, xy[keep], lo, size)
        _mark(hit, pts, lo, size)
    free &= ~hit
    jl, jr = cloud[found[0]], cloud[found[1]]
    d = (jl - jr) / max(float(np.hypot(*(jl - jr))), 1e-9)
    ends = np.array([jr - _PROLONG * d, jl + _PROLONG * d])
    span = float(np.hypot(*(ends[1] - ends[0])))
    line = ends[0] + np.outer(np.arange(0.0, span + 1e-9, 0.5 * _RES), d)
    wall = np.zeros_like(free)
    _mark(wall, line, lo, size)
    free &= ~ndimage.binary_dilation(wall)
    ij = np.indices((size, size)).transpose(1, 2, 0)
    free &= np.hypot(*((lo + (ij + 0.5) * _RES) - centre).transpose(2, 0, 1)) <= radius
    labels, _ = ndimage.label(free)
    ia, ib = _cell(a, lo, size), _cell(b, lo, size)
    if ia is None or ib is None:
        return False
    la, lb = labels[ia], labels[ib]
    return bool(la and lb and la != lb)


def _mark(grid: NDArray[np.bool_], xy: FloatArray, lo: FloatArray, size: int) -> None:
    """Set the cells of ``grid`` (``size`` × ``size``, cell (0, 0)'s corner at ``lo``) holding the points ``xy``."""
    ij = np.floor((xy - lo) / _RES).astype(np.int64)
    ok = (ij[:, 0] >= 0) & (ij[:, 0] < size) & (ij[:, 1] >= 0) & (ij[:, 1] < size)
    grid[ij[ok, 0], ij[ok, 1]] = True


def _cell(xy: FloatArray, lo: FloatArray, size: int) -> tuple[int, int] | None:
    """The cell holding ``xy``, or None outside the grid."""
    i, j = (int(k) for k in np.floor((np.asarray(xy, dtype=float) - lo) / _RES))
    return (i, j) if 0 <= i < size and 0 <= j < size else None
