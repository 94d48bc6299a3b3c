"""Geometric features of one 2D laser scan, in the spirit of Mozos et al. (2005) (ICRA 2014 §IV-C.1, ref [20]).

Mozos et al. describe a 360° scan by statistics of its beam lengths (B-features) and of the polygon its
end points span (P-features). We keep both families on whatever field of view the scan has (the
simulated robot's laser covers 180°; the model card says which it was trained on). Beams without a
return count as ``max_range`` (clipped at ``CLIP`` m) and their fraction is a feature itself.

Deviation: Mozos et al. boost ~150 single-feature stumps; we use these features and a multinomial logistic
regression on their standardised values and squares (``scene_classifier.py``), which is enough for the
three appearance classes and gives calibrated probabilities for the factor graph.

Real scans differ from ray-cast ones in three ways the features must survive (``docs/models/laser-classifier.md``):

- **beam spacing**: a scan finer than 1° is decimated to ≈ 1° first (:func:`decimate`), so per-beam statistics
  (differences, gaps, run lengths) mean the same on a 0.5° SICK and on the simulator's 1° laser;
- **clutter** (furniture, people) shortens some beams in front of the walls: the *envelope* features use the
  scan's upper envelope (the largest range within ±``ENVELOPE_DEG``°), which looks past clutter narrower than
  the window to the walls behind it, and high percentiles of range instead of the mean;
- **glass and open doors** give no return or far returns: the far end points' hull and principal extents;
- **failed returns**: a real laser misses beams on glass, dark or grazing surfaces in short runs between returns
  (freiburg-101's SICK: 10 % of a hallway scan's beams, about nine runs a scan, median 1.5°), which the
  simulator's 1 % independent dropouts do not reproduce. Counted as far, each run is a 15 m spike that makes a
  corridor's end-point polygon jagged (compactness 0.09 real against 0.44 simulated at the same poses). The
  *filled* features (names ``filled:<name>``, :data:`ALL_NAMES`) are every feature again on the scan with each run
  of misses up to ``FILL_DEG``° wide interpolated from the returns beside it (:func:`fill_short_misses`); wider
  runs stay far (open doors, glass fronts, corridor ends beyond the range).

The first 30 names are the original Mozos-style set; a model lists the names it uses (``feature_names``) and
:func:`select_features` picks them, so a model trained on the 30 still loads and scores.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError

FloatArray = NDArray[np.float64]
#: Beam lengths are clipped here (m): farther returns say "open", their exact length adds only noise.
CLIP = 15.0
#: The original Mozos-style features come first in :data:`FEATURE_NAMES`.
MOZOS_COUNT = 30
#: Half-width (degrees) of the window of the upper envelope.
ENVELOPE_DEG = 6

FEATURE_NAMES: tuple[str, ...] = (
    "mean_range", "std_range", "median_range", "min_range", "max_range", "no_return_fraction",
    "mean_abs_diff", "std_diff", "gaps_0.5m", "gaps_1.5m", "log_area", "log_perimeter", "compactness",
    "area_per_perimeter", "sqrt_major", "sqrt_minor", "axis_ratio", "frac_below_1m", "frac_below_2m",
    "frac_below_4m", "log_kurtosis", "side_width", "front_range", "centroid_distance", "std_centroid_distance",
    "mean_inverse_range", "frac_above_8m", "log_mean_range", "quartile_spread", "longest_run_above_4m",
    # Clutter-robust additions (envelope, high percentiles, far end points).
    "p75_range", "p90_range", "env_mean", "env_median", "env_min", "env_log_area", "env_compactness",
    "env_side_width", "env_front", "env_sqrt_major", "env_sqrt_minor", "env_axis_ratio", "env_frac_below_2m",
    "env_frac_above_4m", "hull_log_area", "far_sqrt_major", "far_sqrt_minor", "far_axis_ratio", "clutter_fraction",
    "openings",
)
#: Prefix of a feature computed on the scan with its short no-return runs filled (:func:`fill_short_misses`).
FILLED = "filled:"
#: Every feature a model may list: :data:`FEATURE_NAMES`, then each of them filled.
ALL_NAMES: tuple[str, ...] = FEATURE_NAMES + tuple(FILLED + n for n in FEATURE_NAMES)
#: Widest run of no-return beams (degrees) taken for a failed return and filled.
FILL_DEG = 10.0


def decimate(ranges: FloatArray, angles: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Every k-th beam of a scan finer than 1° (k = round(1° / spacing)); coarser scans unchanged."""
    r, a = np.asarray(ranges, dtype=float), np.asarray(angles, dtype=float)
    if a.size < 3:
        return r, a
    step = int(round(math.radians(1.0) / max(abs(float(a[-1] - a[0])) / (a.size - 1), 1e-9)))
    return (r[::step], a[::step]) if step >= 2 else (r, a)


def fill_short_misses(
    r: FloatArray, miss: NDArray[np.bool_], a: FloatArray, *, max_deg: float = FILL_DEG
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """``r`` with every run of ``miss`` beams at most ``max_deg``° wide linearly interpolated (over the beam
    index) from the nearest returns on each side (the nearest one at a scan end), and the misses left."""
    if not miss.any() or miss.all() or a.size < 2:
        return r, miss
    step = math.degrees(abs(float(a[-1] - a[0])) / (a.size - 1))
    edges = np.diff(np.concatenate([[0], miss.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    short = np.zeros(r.size + 1, dtype=np.int32)
    for s, e in zip(starts, ends):
        if (e - s) * step <= max_deg + 1e-9:
            short[s] += 1
            short[e] -= 1
    fill = np.cumsum(short[:-1]) > 0
    if not fill.any():
        return r, miss
    idx = np.arange(r.size)
    out = r.copy()
    out[fill] = np.interp(idx[fill], idx[~miss], r[~miss])
    return out, miss & ~fill


def scan_features(
    ranges: FloatArray, angles: FloatArray, *, range_max: float, robust: bool = True, filled: bool = False
) -> FloatArray:
    """:data:`FEATURE_NAMES` of one scan (the first 30 only unless ``robust``), followed with ``filled`` by the
    same on the scan with its short no-return runs filled (:data:`ALL_NAMES` when ``robust``): ``ranges`` and
    ``angles`` (radians, laser frame) ``(n,)``; ``inf`` = no return."""
    r_raw, a = decimate(ranges, angles)
    miss = ~np.isfinite(r_raw) | (r_raw > range_max)
    r = np.minimum(np.where(miss, range_max, r_raw), CLIP)
    parts = [_mozos(r, a, miss)] + ([_robust(r, a)] if robust else [])
    if filled:
        rf, mf = fill_short_misses(r, miss, a)
        parts += [_mozos(rf, a, mf)] + ([_robust(rf, a)] if robust else [])
    return np.concatenate(parts)


def model_features(ranges: FloatArray, angles: FloatArray, *, range_max: float, names: list[str]) -> FloatArray:
    """The features a model lists (``feature_names``), in its order; the robust and the filled ones computed
    only if listed."""
    filled = any(n.startswith(FILLED) for n in names)
    robust = filled or any(FEATURE_NAMES.index(n) >= MOZOS_COUNT for n in names)
    return select_features(scan_features(ranges, angles, range_max=range_max, robust=robust, filled=filled), names)


def _polygon(r: FloatArray, a: FloatArray) -> tuple[float, float]:
    """Area and perimeter of the end-point polygon closed through the sensor."""
    px, py = np.concatenate([[0.0], r * np.cos(a)]), np.concatenate([[0.0], r * np.sin(a)])
    area = 0.5 * abs(float(np.dot(px, np.roll(py, -1)) - np.dot(py, np.roll(px, -1))))
    return area, float(np.hypot(np.diff(px, append=px[0]), np.diff(py, append=py[0])).sum())


def _extents(pts: FloatArray) -> tuple[float, float]:
    """Square roots of the principal variances (ddof 1) of ``(n, 2)`` points (major, minor); closed form."""
    if len(pts) < 3:
        return 1e-4, 1e-4
    d = pts - pts.mean(axis=0)
    sxx, syy, sxy = (float(v) / (len(pts) - 1) for v in (d[:, 0] @ d[:, 0], d[:, 1] @ d[:, 1], d[:, 0] @ d[:, 1]))
    mid, rad = 0.5 * (sxx + syy), math.hypot(0.5 * (sxx - syy), sxy)
    return math.sqrt(max(mid + rad, 1e-9)), math.sqrt(max(mid - rad, 1e-9))


def _percentile(ordered: FloatArray, q: float) -> float:
    """``np.percentile`` (linear) of already sorted values."""
    h = (ordered.size - 1) * q / 100.0
    lo = int(math.floor(h))
    hi = min(lo + 1, ordered.size - 1)
    return float(ordered[lo] + (h - lo) * (ordered[hi] - ordered[lo]))


def _side_width(r: FloatArray, a: FloatArray) -> float:
    """Shortest beam on each side (45°-135° left and right) summed: a corridor width."""
    left = r[(a > np.pi / 4) & (a < 3 * np.pi / 4)]
    right = r[(a < -np.pi / 4) & (a > -3 * np.pi / 4)]
    return float((left.min() if left.size else CLIP) + (right.min() if right.size else CLIP))


def _robust(r: FloatArray, a: FloatArray) -> FloatArray:
    """The clutter-robust features (the names after the first 30)."""
    step = max(abs(float(a[-1] - a[0])) / max(a.size - 1, 1), 1e-9)
    half = max(1, int(round(math.radians(ENVELOPE_DEG) / step)))
    env = ndimage.maximum_filter1d(r, size=2 * half + 1, mode="nearest")
    area, perim = _polygon(env, a)
    pts = np.column_stack([env * np.cos(a), env * np.sin(a)])
    major, minor = _extents(pts)
    front = env[np.abs(a) < np.pi / 12]
    ordered, env_ordered = np.sort(r), np.sort(env)
    far = r >= _percentile(ordered, 50)
    fpts = np.column_stack([r[far] * np.cos(a[far]), r[far] * np.sin(a[far])])
    fmajor, fminor = _extents(fpts)
    try:
        hull = ConvexHull(np.vstack([[0.0, 0.0], np.column_stack([r * np.cos(a), r * np.sin(a)])])).volume
    except QhullError:
        hull = 0.0
    # Openings: runs of the envelope beyond 1.5x its median (doors, corridor ends, glass), per 180°.
    env_median = _percentile(env_ordered, 50)
    open_ = env > 1.5 * env_median
    openings = int(np.count_nonzero(np.diff(open_.astype(int)) == 1) + int(open_[0]))
    span = max(abs(float(a[-1] - a[0])), 1e-9)
    return np.array([
        _percentile(ordered, 75), _percentile(ordered, 90), env.mean(), env_median, env_ordered[0], np.log1p(area),
        4 * np.pi * area / max(perim**2, 1e-9), _side_width(env, a), front.mean() if front.size else env.mean(),
        major, minor, minor / major, (env < 2.0).mean(), (env > 4.0).mean(), np.log1p(hull), fmajor, fminor,
        fminor / fmajor, (env - r > 0.5).mean(), openings * math.pi / span,
    ])


def select_features(features: FloatArray, names: list[str]) -> FloatArray:
    """The columns of :func:`scan_features` output ``(..., F)`` a model lists in ``feature_names``."""
    return np.asarray(features)[..., [ALL_NAMES.index(n) for n in names]]


def _mozos(r: FloatArray, a: FloatArray, miss: NDArray[np.bool_]) -> FloatArray:
    """The original 30 (``r`` clipped, decimated ranges; ``miss`` their no-return mask)."""
    n = r.size
    d = np.diff(r)
    # Polygon of the beam end points (closed through the sensor, since the view is not all-round).
    x, y = r * np.cos(a), r * np.sin(a)
    px, py = np.concatenate([[0.0], x]), np.concatenate([[0.0], y])
    area = 0.5 * abs(float(np.dot(px, np.roll(py, -1)) - np.dot(py, np.roll(px, -1))))
    perim = float(np.hypot(np.diff(px, append=px[0]), np.diff(py, append=py[0])).sum())
    pts = np.column_stack([x, y])
    cen = pts.mean(axis=0)
    ev = np.sort(np.linalg.eigvalsh(np.cov((pts - cen).T)))[::-1]
    major, minor = np.sqrt(max(ev[0], 1e-9)), np.sqrt(max(ev[1], 1e-9))
    cd = np.hypot(*(pts - cen).T)
    std = float(r.std())
    kurt = float(((r - r.mean()) ** 4).mean() / max(std**4, 1e-9))
    # Width across the heading: shortest beam on each side (45°-135° left, right), as a corridor width.
    left = r[(a > np.pi / 4) & (a < 3 * np.pi / 4)]
    right = r[(a < -np.pi / 4) & (a > -3 * np.pi / 4)]
    side = (left.min() if left.size else CLIP) + (right.min() if right.size else CLIP)
    front = r[np.abs(a) < np.pi / 12]
    long = r > 4.0
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], long.astype(int), [0]]))))[::2] if long.any() else [0]
    q1, q3 = np.percentile(r, [25, 75])
    return np.array([
        r.mean(), std, np.median(r), r.min(), r.max(), miss.mean(),
        np.abs(d).mean(), d.std(), (np.abs(d) > 0.5).mean(), (np.abs(d) > 1.5).mean(),
        np.log1p(area), np.log1p(perim), 4 * np.pi * area / max(perim**2, 1e-9),
        area / max(perim, 1e-9), major, minor, minor / major,
        (r < 1.0).mean(), (r < 2.0).mean(), (r < 4.0).mean(), np.log1p(kurt), side,
        front.mean() if front.size else r.mean(), float(np.hypot(*cen)), cd.std(),
        (1.0 / np.maximum(r, 0.05)).mean(), (r > 8.0).mean(), np.log(np.maximum(r, 0.05).mean()), q3 - q1,
        float(max(runs)) / n,
    ])


def batch_features(ranges: FloatArray, angles: FloatArray, *, range_max: float, filled: bool = False) -> FloatArray:
    """``(N, n)`` ranges sharing one angle grid → ``(N, F)`` features (:data:`FEATURE_NAMES`; :data:`ALL_NAMES`
    with ``filled``)."""
    return np.stack([scan_features(r, angles, range_max=range_max, filled=filled) for r in np.atleast_2d(ranges)])
