"""Ray casting agrees with an independent fine-step ray march, and simulated scans with the map."""

from __future__ import annotations

import math

import numpy as np

from mapping.geometry import compose
from mapping.simulation.raycast import cast_rays
from mapping.simulation.simulator import Tour

STEP = 0.002  # metres, the reference march's step


def march(occupied: np.ndarray, res: float, origin: np.ndarray, angle: float, max_range: float) -> float:
    """Reference: walk the ray in STEP increments and return the first sample inside an occupied cell."""
    h, w = occupied.shape
    s = np.arange(0.0, max_range + STEP, STEP)
    s = s[s <= max_range]
    x = origin[0] + s * math.cos(angle)
    y = origin[1] + s * math.sin(angle)
    col = np.floor(x / res).astype(int)
    row = np.floor(h - y / res).astype(int)
    inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
    hit = np.zeros(s.shape, dtype=bool)
    hit[inside] = occupied[row[inside], col[inside]]
    return float(s[np.argmax(hit)]) if hit.any() else math.inf


def march_any(occupied: np.ndarray, res: float, pose: np.ndarray, angle: float, max_range: float) -> list[float]:
    """March from the pose and from poses 2e-6 off (the truth file's rounding): a ray through an exact
    cell corner may go either way, and both are right."""
    out = [march(occupied, res, pose[:2], angle, max_range)]
    for d in ((2e-6, 0, 0), (-2e-6, 0, 0), (0, 2e-6, 0), (0, -2e-6, 0), (0, 0, 2e-6), (0, 0, -2e-6)):
        out.append(march(occupied, res, pose[:2] + np.array(d[:2]), angle + d[2], max_range))
    return out


def test_cast_matches_reference_march_on_random_grid() -> None:
    rng = np.random.default_rng(3)
    occ = rng.random((80, 120)) < 0.04
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    res = 0.05
    origins = rng.uniform([0.2, 0.2], [5.8, 3.8], size=(300, 2))
    angles = rng.uniform(-math.pi, math.pi, size=300)
    got = cast_rays(occ, res, origins, angles, max_range=30.0)
    corner_clips = 0
    for o, a, r in zip(origins, angles, got):
        ref = march(occ, res, o, a, 30.0)
        if ref == 0.0:
            assert r == 0.0
            continue
        # Never later than the march (which overshoots a boundary by less than one step) ...
        assert r <= ref + 1e-9, (o, a, r, ref)
        if r < ref - STEP - 1e-9:
            # ... and earlier only where the ray clips a cell corner the march stepped over:
            # just past r the ray is inside an occupied cell, and the march finds nothing before r.
            corner_clips += 1
            p = o + (r + 1e-7) * np.array([math.cos(a), math.sin(a)])
            assert occ[int(np.floor(80 - p[1] / res)), int(np.floor(p[0] / res))], (o, a, r)
            assert math.isinf(march(occ, res, o, a, r - 1e-7)), (o, a, r)
    assert corner_clips < 15


def test_thin_wall_is_not_skipped_and_out_of_range_is_inf() -> None:
    occ = np.zeros((40, 400), dtype=bool)
    occ[:, 300] = True  # one pixel thick wall at x in [15.0, 15.05]
    r = cast_rays(occ, 0.05, np.array([1.0, 1.0]), np.array([0.0, math.pi, 1e-3]), max_range=30.0)
    assert abs(r[0] - 14.0) < 1e-9
    assert math.isinf(r[1])
    assert abs(r[2] - 14.0 / math.cos(1e-3)) < 1e-6
    short = cast_rays(occ, 0.05, np.array([1.0, 1.0]), np.array([0.0]), max_range=10.0)
    assert math.isinf(short[0])


def test_scans_agree_with_map_at_true_pose(small_tour: Tour) -> None:
    floor = small_tour.floor
    cfg_noise = 0.01
    scans = [e for e in small_tour.events if e.type == "scan"]
    truth = small_tour.truth
    assert len(scans) == len(truth)
    rng = np.random.default_rng(0)
    checked = dropped = 0
    for k in rng.choice(len(scans), size=25, replace=False):
        scan, tr = scans[int(k)], truth[int(k)]
        assert scan.t == tr.t
        pose = compose(small_tour.start_pose, np.array([tr.x, tr.y, tr.theta]))
        angles = pose[2] + scan.angles()
        for beam in range(0, scan.n_beams, 6):
            r = scan.ranges[beam]
            if not math.isfinite(r):
                dropped += 1
                continue
            checked += 1
            refs = march_any(floor.occupied, floor.resolution, pose, float(angles[beam]), scan.range_max)
            # Range noise is Gaussian with std 0.01 m.
            assert min(abs(r - ref) for ref in refs) <= 5 * cfg_noise + STEP + 1e-4, (scan.t, beam, r, refs)
    assert checked > 600
    # Dropouts (1 %) and beams longer than 30 m are the only non-returns indoors.
    assert dropped <= 0.05 * (checked + dropped)


def test_dropouts_are_null_in_the_file(small_tour: Tour, tmp_path) -> None:
    import json

    small_tour.write(tmp_path / "tour")
    nulls = total = 0
    with (tmp_path / "tour" / "tour.jsonl").open() as fh:
        for line in fh:
            rec = json.loads(line)
            if rec["type"] == "scan":
                assert len(rec["ranges"]) == 181
                assert all(r is None or 0.05 <= r <= 30.0 for r in rec["ranges"])
                nulls += sum(r is None for r in rec["ranges"])
                total += len(rec["ranges"])
    # Indoors nearly every beam returns: the nulls are the 1 % dropouts (binomial, generous bound).
    assert 0.004 < nulls / total < 0.02


_GRID_RNG = np.random.default_rng(17)
_GRID = _GRID_RNG.random((60, 60)) < 0.05


def _check_against_march(ox: float, oy: float, a: float) -> None:
    r = float(cast_rays(_GRID, 0.05, np.array([ox, oy]), np.array([a]), max_range=30.0)[0])
    ref = march(_GRID, 0.05, np.array([ox, oy]), a, 30.0)
    if ref == 0.0:
        assert r == 0.0
        return
    assert r <= ref + 1e-9
    if math.isfinite(r) and r < ref - STEP - 1e-9:
        p = np.array([ox, oy]) + (r + 1e-7) * np.array([math.cos(a), math.sin(a)])
        assert _GRID[int(np.floor(60 - p[1] / 0.05)), int(np.floor(p[0] / 0.05))]
        assert math.isinf(march(_GRID, 0.05, np.array([ox, oy]), a, r - 1e-7))
    if not math.isfinite(r):
        assert not math.isfinite(ref)


def test_property_cast_never_misses_what_the_march_sees() -> None:
    from hypothesis import assume, given, settings
    from hypothesis import strategies as st

    coord = st.floats(min_value=-0.5, max_value=3.5, allow_nan=False)

    @settings(max_examples=300, deadline=None, derandomize=True)
    @given(coord, coord, st.floats(min_value=-math.pi, max_value=math.pi, allow_nan=False))
    def prop(ox: float, oy: float, a: float) -> None:
        # An origin on a grid line can send a ray exactly along it: measure zero, and either answer is right.
        for v in (ox / 0.05, oy / 0.05):
            assume(abs(v - round(v)) > 1e-6)
        _check_against_march(ox, oy, a)

    prop()
