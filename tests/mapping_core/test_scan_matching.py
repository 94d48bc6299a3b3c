"""Point-to-line ICP and correlative search on ray-cast scans of synthetic layouts."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import ScanMatchConfig
from mapping.events import ScanEvent
from mapping.filter.scan_matching import correlative_search, match_scans, prepare_reference, scan_points
from mapping.geometry import between, compose, wrap_angle


def _err(pose: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    return float(np.hypot(*(pose[:2] - truth[:2]))), float(abs(wrap_angle(pose[2] - truth[2])))


@pytest.mark.parametrize("offset", [(0.3, -0.2, 5.0), (-0.4, 0.25, -8.0), (0.1, 0.1, 0.0)])
def test_icp_recovers_known_offset(room, rng, offset):
    a_pose = np.array([4.0, 2.5, 0.3])
    b_pose = compose(a_pose, [offset[0], offset[1], np.deg2rad(offset[2])])
    a, b = room.cast(a_pose, rng=rng), room.cast(b_pose, rng=rng)
    truth = between(a_pose, b_pose)
    res = match_scans(a, b, initial=np.zeros(3), config=ScanMatchConfig(correlative="off"))
    dt, dth = _err(res.pose, truth)
    assert res.converged, res.reason
    assert dt < 0.02 and dth < np.deg2rad(0.5)
    assert res.fitness > 0.8 and res.rmse < 0.03
    # Information is symmetric positive definite (from the final Hessian).
    assert np.allclose(res.information, res.information.T)
    assert np.linalg.eigvalsh(res.information)[0] > 0


def test_correlative_search_recovers_large_offset(room, rng):
    a_pose = np.array([4.0, 2.5, 0.3])
    b_pose = compose(a_pose, [0.3, -0.2, np.deg2rad(5.0)])
    a, b = room.cast(a_pose, rng=rng), room.cast(b_pose, rng=rng)
    truth = between(a_pose, b_pose)
    guess = compose(truth, [0.8, 0.6, np.deg2rad(-20.0)])  # 1 m and 20° off
    ref = prepare_reference(a)
    coarse = correlative_search(ref, b, initial=guess)
    full = match_scans(ref, b, initial=guess, config=ScanMatchConfig(correlative="always"))
    auto = match_scans(ref, b, initial=guess)
    # The grid search alone lands within a couple of cells and one angular step...
    dt, dth = _err(coarse, truth)
    assert dt < 0.1 and dth <= np.deg2rad(1.0) + 1e-9
    # ...and ICP from there is as exact as from a good guess.
    for r in (full, auto):
        dt, dth = _err(r.pose, truth)
        assert r.converged and dt < 0.02 and dth < np.deg2rad(0.5)
    assert full.used_correlative


def test_icp_alone_fails_where_correlative_succeeds(room, rng):
    a_pose = np.array([4.0, 2.5, 0.3])
    b_pose = compose(a_pose, [0.3, -0.2, np.deg2rad(5.0)])
    a, b = room.cast(a_pose, rng=rng), room.cast(b_pose, rng=rng)
    truth = between(a_pose, b_pose)
    guess = compose(truth, [1.0, 1.0, np.deg2rad(28.0)])
    icp_only = match_scans(a, b, initial=guess, config=ScanMatchConfig(correlative="off"))
    auto = match_scans(a, b, initial=guess)
    assert not (icp_only.converged and _err(icp_only.pose, truth)[0] < 0.05)
    assert auto.converged and auto.used_correlative
    assert _err(auto.pose, truth)[0] < 0.02


def test_corridor_against_room_is_rejected(room, corridor, rng):
    a = room.cast((4.0, 2.5, 0.3), rng=rng)
    c = corridor.cast((30.0, 1.0, 0.0), rng=rng)
    res = match_scans(a, c, initial=np.zeros(3))
    assert not res.converged
    assert res.reason


def test_unresolvable_offset_is_rejected(room, rng):
    a_pose = np.array([2.0, 1.5, 0.0])
    a = room.cast(a_pose, rng=rng)
    b = room.cast((6.0, 4.5, np.pi), rng=rng)  # facing the other way across the room
    truth = between(a_pose, np.array([6.0, 4.5, np.pi]))
    res = match_scans(a, b, initial=compose(truth, [3.0, -2.0, 1.5]), config=ScanMatchConfig(correlative="off"))
    assert not res.converged


def test_featureless_corridor_is_degenerate(corridor, rng):
    a = corridor.cast((30.0, 1.0, 0.0), rng=rng)
    b = corridor.cast((30.5, 1.0, 0.0), rng=rng)
    res = match_scans(a, b, initial=np.zeros(3))
    assert not res.converged
    assert "degenerate" in res.reason


def test_too_few_points_is_not_converged():
    pts = np.array([[1.0, 0.0], [1.0, 0.1], [1.0, 0.2]])
    res = match_scans(pts, pts, initial=np.zeros(3))
    assert not res.converged and res.reason == "too few points"


def test_reference_reuse_gives_identical_results(room, rng):
    a = room.cast((4.0, 2.5, 0.3), rng=rng)
    b = room.cast(compose([4.0, 2.5, 0.3], [0.2, 0.1, 0.05]), rng=rng)
    ref = prepare_reference(a)
    r1 = match_scans(ref, b, initial=np.zeros(3))
    r2 = match_scans(a, b, initial=np.zeros(3))
    assert np.array_equal(r1.pose, r2.pose) and r1.iterations == r2.iterations


def test_scan_points_uses_laser_pose():
    scan = ScanEvent(
        t=0.0, angle_min=-np.pi / 2, angle_increment=np.pi / 2, range_min=0.1, range_max=10.0,
        ranges=[1.0, 2.0, None], laser_pose=(0.5, 0.0, 0.0),
    )
    pts = scan_points(scan)
    assert pts.shape == (2, 2)
    assert np.allclose(pts, [[0.5, -1.0], [2.5, 0.0]])


def test_forward_and_backward_matches_are_inverse(room, rng):
    from mapping.geometry import inverse

    a_pose, b_pose = np.array([3.0, 2.0, 0.2]), np.array([3.6, 2.3, 0.45])
    a, b = room.cast(a_pose, rng=rng), room.cast(b_pose, rng=rng)
    ab = match_scans(a, b, initial=np.zeros(3))
    ba = match_scans(b, a, initial=np.zeros(3))
    assert ab.converged and ba.converged
    loop = compose(ab.pose, ba.pose)
    assert np.hypot(*loop[:2]) < 0.01 and abs(loop[2]) < np.deg2rad(0.3)
    assert np.allclose(inverse(ba.pose), ab.pose, atol=0.01)


def test_robust_to_clutter_points(room, rng):
    """15 % of the current scan replaced by points on things the reference never saw (people walking by)."""
    a_pose = np.array([4.0, 2.5, 0.3])
    b_pose = compose(a_pose, [0.25, 0.15, np.deg2rad(-6.0)])
    a, b = room.cast(a_pose, rng=rng), room.cast(b_pose, rng=rng)
    idx = rng.choice(len(b), size=int(0.15 * len(b)), replace=False)
    b = b.copy()
    b[idx] *= rng.uniform(0.3, 0.8, (len(idx), 1))  # returns cut short by an obstacle
    res = match_scans(a, b, initial=np.zeros(3), config=ScanMatchConfig(correlative="off"))
    dt, dth = _err(res.pose, between(a_pose, b_pose))
    assert res.converged and dt < 0.02 and dth < np.deg2rad(0.5)
    assert res.fitness < 0.9  # the clutter is not counted as inliers


@pytest.mark.parametrize("factor", [3, 4])
def test_branch_and_bound_equals_exhaustive_search(room, rng, factor):
    """The multi-level bound never prunes the optimum: same best score as scoring every cell."""
    from mapping.filter.scan_matching import _lookup

    a = room.cast((4.0, 2.5, 0.3), rng=rng)
    b = room.cast(compose([4.0, 2.5, 0.3], [0.4, -0.3, 0.2]), rng=rng)
    cfg = ScanMatchConfig(
        search_window_xy=0.6, search_window_theta_deg=6.0, search_step_theta_deg=2.0, search_coarse_factor=factor
    )
    ref = prepare_reference(a, config=cfg)
    init = np.array([0.1, 0.1, 0.1])
    best = correlative_search(ref, b, initial=init, config=cfg)
    fld = ref.likelihood_field()

    def score(pose: np.ndarray) -> float:
        c, s = np.cos(pose[2]), np.sin(pose[2])
        w = b @ np.array([[c, -s], [s, c]]).T + pose[:2]
        ij = np.floor((w - fld.origin) / fld.resolution).astype(np.int64)
        return float(_lookup(fld.fine, ij[:, 0], ij[:, 1]).sum())

    res, half = fld.resolution, int(np.ceil(cfg.search_window_xy / fld.resolution))
    brute = max(
        score(np.array([init[0] + i * res, init[1] + j * res, init[2] + np.deg2rad(t)]))
        for t in (-6.0, -4.0, -2.0, 0.0, 2.0, 4.0, 6.0)
        for i in range(-half, half + 1)
        for j in range(-half, half + 1)
    )
    assert score(best) == pytest.approx(brute, rel=1e-12)


def test_field_lookup_matches_clipped_fancy_indexing(rng):
    """The flat-index lookup of the correlative search reads the same cells as grid[clip(ix), clip(iy)],
    also for off-grid indices and index arrays that broadcast against each other."""
    from mapping.filter.scan_matching import _lookup

    grid = rng.random((37, 23))
    ix = rng.integers(-10, 50, size=(5, 4, 1, 30))
    iy = rng.integers(-10, 40, size=(5, 1, 4, 30))
    expected = grid[np.clip(ix, 0, 36), np.clip(iy, 0, 22)]
    got = _lookup(grid, ix, iy)
    assert got.shape == (5, 4, 4, 30)
    np.testing.assert_array_equal(got, expected)


def test_window_max_matches_sliding_window(rng):
    from numpy.lib.stride_tricks import sliding_window_view

    from mapping.filter.scan_matching import _window_max

    a = rng.random((23, 17))
    for k in (2, 4, 5):
        for axis in (0, 1):
            np.testing.assert_array_equal(_window_max(a, k, axis=axis), sliding_window_view(a, k, axis=axis).max(axis=-1))


def test_window_max_with_a_step_matches_strided_maxima(rng):
    from mapping.filter.scan_matching import _window_max

    a = rng.random((40, 9))
    got = _window_max(a, 3, axis=0, step=4)
    expected = np.maximum(np.maximum(a[0:32], a[4:36]), a[8:40])
    np.testing.assert_array_equal(got, expected)


def test_pooled_fields_bound_every_block_of_their_size(room, rng):
    """Each branch-and-bound level is the max of the fine field over its block (cells past the end count as 0)."""
    from numpy.lib.stride_tricks import sliding_window_view

    ref = prepare_reference(room.cast((4.0, 2.5, 0.3), rng=rng))
    fld = ref.likelihood_field()
    for size in (4, 8):
        pad = np.pad(fld.fine, ((0, size - 1), (0, size - 1)))
        expected = sliding_window_view(pad, (size, size)).max(axis=(-1, -2))
        np.testing.assert_array_equal(fld.pooled(size), expected)
