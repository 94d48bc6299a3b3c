"""Geometric features of one 2D laser scan, in the spirit of Mozos et al. (2005) (ICRA 2014 §IV-C.1, ref [20]).

Mozos et al. describe a 360° scan by statistics of its beam lengths (B-features) and of the polygon its
end points span (P-features). We keep both families on whatever field of view the scan has (the
simulated robot's laser covers 180°; the model card says which it was trained on). Beams without a
return count as ``max_range`` (clipped at ``CLIP`` m) and their fraction is a feature itself.

Deviation: Mozos et al. boost ~150 single-feature stumps; we use 30 features and a multinomial logistic
regression on their standardised values and squares (``laser_classifier.py``), which is enough for the
three appearance classes and gives calibrated probabilities for the factor graph.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
#: Beam lengths are clipped here (m): farther returns say "open", their exact length adds only noise.
CLIP = 15.0

FEATURE_NAMES: tuple[str, ...] = (
    "mean_range", "std_range", "median_range", "min_range", "max_range", "no_return_fraction",
    "mean_abs_diff", "std_diff", "gaps_0.5m", "gaps_1.5m", "log_area", "log_perimeter", "compactness",
    "area_per_perimeter", "sqrt_major", "sqrt_minor", "axis_ratio", "frac_below_1m", "frac_below_2m",
    "frac_below_4m", "log_kurtosis", "side_width", "front_range", "centroid_distance", "std_centroid_distance",
    "mean_inverse_range", "frac_above_8m", "log_mean_range", "quartile_spread", "longest_run_above_4m",
)


def scan_features(ranges: FloatArray, angles: FloatArray, *, range_max: float) -> FloatArray:
    """30 features of one scan: ``ranges`` and ``angles`` (radians, laser frame) ``(n,)``; ``inf`` = no return."""
    r_raw = np.asarray(ranges, dtype=float)
    a = np.asarray(angles, dtype=float)
    miss = ~np.isfinite(r_raw) | (r_raw > range_max)
    r = np.minimum(np.where(miss, range_max, r_raw), CLIP)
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
        (1.0 / np.maximum(r, 0.05)).mean(), (r > 8.0).mean(), np.log(r.mean()), q3 - q1,
        float(max(runs)) / n,
    ])


def batch_features(ranges: FloatArray, angles: FloatArray, *, range_max: float) -> FloatArray:
    """``(N, n)`` ranges sharing one angle grid → ``(N, 30)`` features."""
    return np.stack([scan_features(r, angles, range_max=range_max) for r in np.atleast_2d(ranges)])
