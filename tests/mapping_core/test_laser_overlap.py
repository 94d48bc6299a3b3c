"""Laser point overlap: ~1 for the same place, ~0 for disjoint places, and the incremental row."""

from __future__ import annotations

import numpy as np

from mapping.filter.laser_overlap import NodeScan, overlap_row, overlap_similarity


def test_same_place_overlaps_fully_and_disjoint_places_not(room, rng):
    pose = np.array([4.0, 2.5, 0.3])
    a, b = room.cast(pose, rng=rng), room.cast(pose, rng=rng)  # same place, independent noise
    far = np.array([40.0, 40.0, 0.0])  # the same room's scan placed far away: nothing shared
    s = overlap_similarity([a, b, a], np.array([pose, pose, far]), radius=0.1)
    assert s.shape == (3, 3)
    assert np.allclose(s, s.T) and np.allclose(np.diag(s), 1.0)
    assert s[0, 1] > 0.95
    assert s[0, 2] == 0.0 and s[1, 2] == 0.0


def test_overlap_is_pose_aware(room, rng):
    """Two scans from different places in one room overlap after placing them at their true poses."""
    p1, p2 = np.array([2.0, 2.0, 0.0]), np.array([4.0, 3.0, 0.5])
    a, b = room.cast(p1, rng=rng), room.cast(p2, rng=rng)
    right = overlap_similarity([a, b], np.array([p1, p2]), radius=0.1)[0, 1]
    wrong = overlap_similarity([a, b], np.array([p1, p2 + [0.0, 0.0, 0.8]]), radius=0.1)[0, 1]
    assert right > 0.4 and wrong < 0.5 * right


def test_row_matches_matrix(two_rooms, rng):
    poses = np.array([[x, 2.0, 0.1 * x] for x in range(1, 11)], dtype=float)
    pts = [two_rooms.cast(p, rng=rng) for p in poses]
    full = overlap_similarity(pts, poses, radius=0.1)
    scans = [NodeScan(p) for p in pts]
    row = overlap_row(scans[:-1], poses[:-1], scans[-1], poses[-1], radius=0.1)
    assert np.allclose(row, full[-1, :-1])
    assert ((full >= 0) & (full <= 1)).all()


def test_empty_scan_overlaps_nothing(room, rng):
    a = room.cast((4.0, 2.5, 0.0), rng=rng)
    s = overlap_similarity([a, np.zeros((0, 2))], np.zeros((2, 3)), radius=0.1)
    assert s[0, 1] == 0.0 and s[1, 1] == 1.0
