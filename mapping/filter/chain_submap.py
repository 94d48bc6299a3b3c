"""A local submap as the reference of a node's consecutive match (``nodes.register_submap_nodes``, issue 18).

The node chain's edge is a scan match of the node's scan to its predecessor's (:mod:`mapping.filter.node_store`).
One scan a metre back overlaps the new one little and holds little structure: on fr-clinic a relaxed verdict
takes matches that slide along look-alike walls. Cartographer's local SLAM matches each scan against a local
submap instead. Here the submap of node ``p`` is the scans of nodes ``p-K+1 … p`` put in node ``p``'s frame by
the chain's own registered edges, merged and thinned to one point per voxel, so the match sees more overlap and
more structure: a slide along one wall is held by the others.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from mapping.geometry import compose, inverse, transform_points

FloatArray = NDArray[np.float64]
VOXEL = 0.05  # metres: one submap point per cell, about a scan's own spacing at a few metres' range


def poses_in_last_frame(edges: Sequence[FloatArray]) -> FloatArray:
    """``(len(edges) + 1, 3)``: the poses of a run of nodes in the frame of its last node, given ``edges[i]``, node
    ``i + 1`` in node ``i``'s frame (the chain's consecutive edges). Row ``-1`` is the identity."""
    poses = [np.zeros(3)]
    for e in reversed(edges):
        poses.append(compose(poses[-1], inverse(np.asarray(e, dtype=float).reshape(3))))
    return np.array(poses[::-1]).reshape(-1, 3)


def voxel_thin(points: FloatArray, voxel: float = VOXEL) -> FloatArray:
    """``points`` ``(N, 2)`` with one point kept per ``voxel``-sized square cell (the first in order), in order; so a
    wall seen by several scans is as dense in the submap as in one scan."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        return pts
    cells = np.floor(pts / voxel).astype(np.int64)
    _, first = np.unique(cells, axis=0, return_index=True)
    return pts[np.sort(first)]


def submap_points(
    scans: Sequence[FloatArray], edges: Sequence[FloatArray], *, voxel: float = VOXEL
) -> FloatArray:
    """The local submap ``(M, 2)`` in the frame of the last of ``scans``: every scan ``(N_i, 2)`` (in its node's
    frame) moved by the chain ``edges`` (``len(scans) - 1`` of them, ``edges[i]``: node ``i + 1`` in node ``i``'s
    frame), the newest scan first so its points win each voxel, thinned by :func:`voxel_thin`."""
    if len(edges) != len(scans) - 1:
        raise ValueError(f"edges: {len(edges)} given for {len(scans)} scans (need one fewer)")
    poses = poses_in_last_frame(edges)
    moved = [transform_points(poses[i], np.asarray(scans[i], dtype=float)) for i in reversed(range(len(scans)))]
    return voxel_thin(np.concatenate(moved, axis=0) if moved else np.zeros((0, 2)), voxel)


def node_submap(scans: Sequence[FloatArray], edges: Sequence[FloatArray], node: int, count: int) -> FloatArray:
    """The submap of node ``node`` (:func:`submap_points`) from the store's lists: ``scans[j]`` node ``j``'s scan,
    ``edges[j]`` node ``j`` in node ``j-1``'s frame; the last ``count`` nodes up to ``node`` (fewer at the start)."""
    first = max(0, node - count + 1)
    return submap_points(scans[first : node + 1], [edges[j] for j in range(first + 1, node + 1)])
