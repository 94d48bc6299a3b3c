"""Beams without a return do not draw free space to the sensor's reach: the occupancy grid stays as large as
the real returns (the served grid.png and the viewer's texture are built by the same function)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree
from viewer_helpers import in_process_session, l_tour

from mapping.geometry import compose, inverse
from mapping.map_export import occupancy_grid, returned_beams

RES = 0.05


def _floor_box(first_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 16 x 9 m L floor's bounding box in the map frame (the odometry frame at the first node; the tour's
    odometry is exact), from its corners in the floor's own frame."""
    corners = np.array([[0.0, 0.0, 0.0], [16.0, 0.0, 0.0], [0.0, 9.0, 0.0], [16.0, 9.0, 0.0]])
    xy = compose(inverse(first_pose), corners)[:, :2]
    return xy.min(axis=0), xy.max(axis=0)


def _extent(img: np.ndarray, origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    h, w = img.shape
    lo = origin[:2]
    return lo, lo + np.array([w, h]) * RES


def test_max_range_beams_do_not_star_burst(tmp_path: Path) -> None:
    # A quarter of every scan's beams read exactly range_max = 30 m (a driver's "nothing within range").
    with in_process_session(tmp_path, l_tour(range_max=30.0, max_range_beams=True), particles=1) as live:
        mapper = live.host._core.mapper  # noqa: SLF001 (the in-process host of this test)
        img, origin = live.query(lambda m: occupancy_grid(m, resolution=RES), fresh=True)
        lo, hi = _extent(img, origin)
        box_lo, box_hi = _floor_box(mapper.nodes[0].odom)
        # The returns reach the walls only: the grid is the floor plus the 1 m border, not a 60 m star.
        assert (lo >= box_lo - 1.0 - 2 * RES).all() and (hi <= box_hi + 1.0 + 2 * RES).all(), (lo, hi, img.shape)
        # No max-range beam leaves an occupied cell: every black cell is near a real return.
        ml = mapper.ml_particle()
        ends = []
        for n in mapper.nodes:
            s = n.scan
            a = ml.est[n.id][2] + s.angles()[returned_beams(s)]
            r = s.ranges[returned_beams(s)]
            ends.append(ml.est[n.id][:2] + np.column_stack([r * np.cos(a), r * np.sin(a)]))
        ends = np.vstack(ends)
        rows, cols = np.nonzero(img == 0)
        centres = origin[:2] + np.column_stack([(cols + 0.5) * RES, (img.shape[0] - rows - 0.5) * RES])
        d, _ = cKDTree(ends).query(centres)
        assert d.max() < 2 * RES
        # A short configured clearing along no-return beams grows the grid by at most that distance.
        img2, origin2 = live.query(lambda m: occupancy_grid(m, resolution=RES, no_return_clear_m=2.0), fresh=True)
        lo2, hi2 = _extent(img2, origin2)
        assert (lo2 >= box_lo - 3.0 - 2 * RES).all() and (hi2 <= box_hi + 3.0 + 2 * RES).all(), (lo2, hi2)
        assert (img2 == 254).sum() > (img == 254).sum()  # it does clear something
