"""Register a real laser log (SLAM-corrected poses) to a floor-plan image of the same building.

The plan and the log share no frame and, for hand-drawn or rescaled plans, no scale. The unknowns are a
rotation, a translation, the plan's metres per pixel and whether the image is mirrored. The log's scan
endpoints are matched against the plan's *wall boundary* pixels (occupied pixels with a free 8-neighbour;
plans are black outside the building, so occupied pixels alone would reward endpoints that land outside):

1. **coarse**, every mirror × scale × heading on a grid: the endpoints, rotated and scaled into pixels of a
   plan downsampled ``coarse_factor`` times, are binned into an image and cross-correlated (FFT) with a smooth
   "near a wall" image of the plan, which scores every integer translation at once;
2. **fine**, from the best coarse candidates: trimmed ICP with a similarity transform (Umeyama) against the
   nearest boundary pixel of each endpoint (full-resolution distance transform), shrinking the inlier radius.

The candidate with the most endpoints within ``inlier_m`` of a wall wins; its quality is reported as the
median endpoint-to-wall distance and that inlier fraction (real scans see furniture, people and glass the
plan does not draw, so the fraction is well below 1 even when the registration is right).

Frames: plan pixel ``(row, col)`` of an ``H``-row image has plan coordinates ``u = col + ½``,
``v = H − row − ½`` (y up, as :class:`~mapping.simulation.floor_plan.FloorPlan` draws it), and plan metres
are ``resolution · (u, v)``. A log point ``p`` maps to plan metres by ``R(θ) · M · p + t`` with ``M`` the
identity or the mirror ``diag(1, −1)``: with the fitted resolution the log and the plan's metric frame differ
by a rigid motion (and possibly a mirror), which is what :class:`PlanTransform` stores.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import fft, ndimage

from mapping.events import ScanEvent
from mapping.geometry import compose, wrap_angle
from mapping.io.truth import TruthRecord
from mapping.simulation.floor_plan import FloorPlan

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PlanTransform:
    """Log metres → plan metres: ``R(theta) · M · p + (tx, ty)``; ``resolution`` is the plan's metres per pixel."""

    theta: float
    tx: float
    ty: float
    resolution: float
    mirrored: bool = False

    def points(self, xy: FloatArray) -> FloatArray:
        """``(N, 2)`` log points in plan metres."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        if self.mirrored:
            xy = xy * np.array([1.0, -1.0])
        c, s = math.cos(self.theta), math.sin(self.theta)
        return xy @ np.array([[c, s], [-s, c]]) + np.array([self.tx, self.ty])

    def poses(self, poses: FloatArray) -> FloatArray:
        """``(N, 3)`` log poses in plan metres (headings turned, and negated first when mirrored)."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        th = -poses[:, 2] if self.mirrored else poses[:, 2]
        return np.column_stack([self.points(poses[:, :2]), wrap_angle(th + self.theta)])


@dataclass(frozen=True)
class RegistrationQuality:
    """Endpoint-to-wall distances (plan metres) of the registered endpoints."""

    median_m: float
    inlier_fraction: float
    inlier_m: float
    endpoints: int


@dataclass(frozen=True)
class Registration:
    transform: PlanTransform
    quality: RegistrationQuality
    #: Coarse score of the winner over the best coarse score of the other mirror (> 1: the mirror is clear).
    mirror_margin: float


def scan_endpoints(
    scans: Iterable[tuple[ScanEvent, FloatArray]], *, max_range: float = 30.0, voxel: float = 0.05
) -> FloatArray:
    """World endpoints of every return (``range_min <= r < min(range_max, max_range)``) of posed scans,
    one per ``voxel`` m cell (so long dwells do not outweigh the rest of the building)."""
    out = []
    for scan, pose in scans:
        r = scan.ranges
        a = scan.angle_min + scan.angle_increment * np.arange(r.size)
        ok = np.isfinite(r) & (r >= scan.range_min) & (r < min(scan.range_max, max_range))
        if not ok.any():
            continue
        lp = compose(pose, scan.laser_pose)
        ang = lp[2] + a[ok]
        out.append(np.column_stack([lp[0] + r[ok] * np.cos(ang), lp[1] + r[ok] * np.sin(ang)]))
    if not out:
        raise ValueError("no scan returns to register")
    pts = np.vstack(out)
    keys = np.floor(pts / voxel).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    return pts[np.sort(first)]


def wall_boundary(occupied: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Occupied pixels with a free 8-neighbour (the walls a laser can see)."""
    free_near = ndimage.binary_dilation(~occupied, structure=np.ones((3, 3), dtype=bool))
    return occupied & free_near


class _Plan:
    """The plan's boundary distance transform (pixels) and nearest-boundary indices, in ``(u, v)`` order."""

    def __init__(self, occupied: NDArray[np.bool_]) -> None:
        boundary = wall_boundary(occupied)
        if not boundary.any():
            raise ValueError("the plan has no walls next to free space")
        # Flip rows so that array index [v, u] is plan coordinate (u + ½, v + ½).
        b = boundary[::-1]
        self.dist, (vi, ui) = ndimage.distance_transform_edt(~b, return_indices=True)
        self.near = np.stack([ui + 0.5, vi + 0.5], axis=-1)
        self.shape = b.shape

    def lookup(self, uv: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Distance (px) to the nearest boundary pixel and that pixel's ``(u, v)``; far off-plan points get inf."""
        h, w = self.shape
        ui = np.floor(uv[:, 0]).astype(np.intp)
        vi = np.floor(uv[:, 1]).astype(np.intp)
        inside = (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h)
        d = np.full(len(uv), np.inf)
        near = np.zeros_like(uv)
        near[inside] = self.near[vi[inside], ui[inside]]
        d[inside] = np.hypot(*(uv[inside] - near[inside]).T)
        return d, near


def _umeyama(src: FloatArray, dst: FloatArray) -> tuple[float, float, FloatArray]:
    """Similarity ``dst ≈ s · R(θ) · src + t`` in least squares: ``(s, θ, t)``."""
    ms, md = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - ms, dst - md
    sxx = float((a * a).sum())
    cov = b.T @ a
    theta = math.atan2(cov[1, 0] - cov[0, 1], cov[0, 0] + cov[1, 1])
    c, s_ = math.cos(theta), math.sin(theta)
    scale = (c * (cov[0, 0] + cov[1, 1]) + s_ * (cov[1, 0] - cov[0, 1])) / max(sxx, 1e-12)
    rot = np.array([[c, -s_], [s_, c]])
    return scale, theta, md - scale * (rot @ ms)


def _to_uv(pts: FloatArray, scale: float, theta: float, t: FloatArray) -> FloatArray:
    c, s = math.cos(theta), math.sin(theta)
    return scale * (pts @ np.array([[c, s], [-s, c]])) + t


def _coarse(
    pts: FloatArray, plan: _Plan, *, scales: FloatArray, headings: FloatArray, factor: int, top: int
) -> list[tuple[float, float, float, FloatArray]]:
    """``top`` best ``(score, scale px/m, θ, t px)`` over scales × headings × all translations."""
    h, w = plan.shape
    hc, wc = -(-h // factor), -(-w // factor)
    sigma = float(factor)
    near = np.exp(-0.5 * (plan.dist / sigma) ** 2)
    pad = np.zeros((hc * factor, wc * factor))
    pad[:h, :w] = near
    kern = pad.reshape(hc, factor, wc, factor).mean(axis=(1, 3))
    span = float(np.max(np.ptp(pts, axis=0)) * math.sqrt(2.0))
    extent = int(math.ceil(span * scales.max() / factor)) + 2
    shape = (fft.next_fast_len(hc + extent), fft.next_fast_len(wc + extent))
    fk = fft.rfft2(kern, s=shape)
    centre = pts.mean(axis=0)
    rel = pts - centre
    found: list[tuple[float, float, float, FloatArray]] = []
    for sc in scales:
        for th in headings:
            uv = _to_uv(rel, sc / factor, th, np.zeros(2))
            lo = np.floor(uv.min(axis=0)).astype(int)
            idx = np.floor(uv - lo).astype(int)
            img = np.bincount(idx[:, 1] * shape[1] + idx[:, 0], minlength=shape[0] * shape[1]).reshape(shape)
            # corr[dv, du] = Σ_q kern[q + d] img[q]: the score of shifting the binned points by d.
            corr = fft.irfft2(fk * np.conj(fft.rfft2(img)), s=shape)
            k = int(np.argmax(corr))
            dv, du = np.unravel_index(k, shape)
            dv = dv - shape[0] if dv > shape[0] - extent else dv
            du = du - shape[1] if du > shape[1] - extent else du
            # The binned point q lands in kernel cell q + d: coarse coordinates uv + d − lo, fine ones f times that.
            t_coarse = np.array([du, dv], dtype=float) - lo
            found.append((float(corr.flat[k]), float(sc), float(th), t_coarse * factor))
    found.sort(key=lambda r: -r[0])
    # Undo the centring: uv_fine = sc·R·(p − centre) + t  ⇒  t_full = t − sc·R·centre.
    out = []
    for score, sc, th, t in found[: top * 4]:
        t_full = t - _to_uv(centre[None], sc, th, np.zeros(2))[0]
        if all(abs(sc - o[1]) > 1e-9 or abs(wrap_angle(th - o[2])) > 0.05 for o in out):
            out.append((score, sc, th, t_full))
        if len(out) >= top:
            break
    return out


def _icp(
    pts: FloatArray, plan: _Plan, scale: float, theta: float, t: FloatArray, *, radii_px: list[float], iters: int = 12
) -> tuple[float, float, FloatArray]:
    for radius in radii_px:
        for _ in range(iters):
            uv = _to_uv(pts, scale, theta, t)
            d, near = plan.lookup(uv)
            ok = d <= radius
            if ok.sum() < 10:
                return scale, theta, t
            scale_new, theta_new, t_new = _umeyama(pts[ok], near[ok])
            step = abs(scale_new - scale) / scale + abs(wrap_angle(theta_new - theta)) + float(np.hypot(*(t_new - t))) / 1e3
            scale, theta, t = scale_new, theta_new, t_new
            if step < 1e-6:
                break
    return scale, theta, t


def register_to_plan(
    endpoints: FloatArray,
    occupied: NDArray[np.bool_],
    *,
    resolution_range: tuple[float, float] = (0.035, 0.07),
    scale_step: float = 0.05,
    heading_step_deg: float = 3.0,
    coarse_m: float = 0.4,
    candidates: int = 6,
    inlier_m: float = 0.15,
    allow_mirror: bool = True,
    max_points: int = 20000,
    seed: int = 0,
) -> Registration:
    """Find the :class:`PlanTransform` that puts ``endpoints`` (log metres) on the walls of ``occupied``.

    ``occupied`` is the plan image (row 0 on top), True = occupied. ``resolution_range`` bounds the plan's
    metres per pixel, searched in relative steps of ``scale_step``; headings every ``heading_step_deg``; the coarse
    grid has cells of about ``coarse_m`` metres."""
    rng = np.random.default_rng(seed)
    pts_all = np.asarray(endpoints, dtype=float).reshape(-1, 2)
    pts = pts_all[rng.choice(len(pts_all), max_points, replace=False)] if len(pts_all) > max_points else pts_all
    plan = _Plan(occupied)
    lo, hi = resolution_range
    n_sc = max(1, int(math.ceil(math.log(hi / lo) / math.log1p(scale_step)))) + 1
    scales = 1.0 / np.geomspace(lo, hi, n_sc)  # pixels per metre
    headings = np.deg2rad(np.arange(0.0, 360.0, heading_step_deg))
    mirrors = (False, True) if allow_mirror else (False,)
    factor = max(1, int(round(coarse_m / math.sqrt(lo * hi))))
    best: tuple[float, bool, float, float, FloatArray] | None = None
    coarse_best = {}
    for mirrored in mirrors:
        p = pts * np.array([1.0, -1.0]) if mirrored else pts
        cands = _coarse(p, plan, scales=scales, headings=headings, factor=factor, top=candidates)
        coarse_best[mirrored] = cands[0][0]
        for _, sc, th, t in cands:
            radii = [x * sc for x in (1.0, 0.5, 0.25, inlier_m)]
            sc2, th2, t2 = _icp(p, plan, sc, th, t, radii_px=radii)
            d, _ = plan.lookup(_to_uv(p, sc2, th2, t2))
            frac = float(np.mean(d / sc2 <= inlier_m))
            if best is None or frac > best[0]:
                best = (frac, mirrored, sc2, th2, t2)
    assert best is not None
    _, mirrored, sc, th, t = best
    res = 1.0 / sc
    transform = PlanTransform(theta=float(wrap_angle(th)), tx=float(t[0] * res), ty=float(t[1] * res),
                              resolution=float(res), mirrored=mirrored)
    quality = registration_quality(pts_all, occupied, transform, inlier_m=inlier_m, _plan=plan)
    other = [v for k, v in coarse_best.items() if k != mirrored]
    margin = float(coarse_best[mirrored] / other[0]) if other and other[0] > 0 else float("inf")
    return Registration(transform, quality, margin)


def registration_quality(
    endpoints: FloatArray, occupied: NDArray[np.bool_], transform: PlanTransform, *, inlier_m: float = 0.15,
    _plan: _Plan | None = None,
) -> RegistrationQuality:
    """Median distance (plan metres) of the endpoints to the nearest wall boundary pixel, and the share within
    ``inlier_m``. Endpoints off the image count as infinitely far."""
    plan = _plan or _Plan(occupied)
    uv = transform.points(endpoints) / transform.resolution
    d, _ = plan.lookup(uv)
    d_m = d * transform.resolution
    return RegistrationQuality(
        median_m=float(np.median(d_m)), inlier_fraction=float(np.mean(d_m <= inlier_m)), inlier_m=inlier_m,
        endpoints=int(len(d_m)),
    )


def plan_truth(
    scans: Iterable[tuple[ScanEvent, FloatArray]], floor: FloorPlan, transform: PlanTransform
) -> list[TruthRecord]:
    """One truth record per posed scan: the base pose in plan metres and the plan's room under it.

    ``floor`` must be drawn at ``transform.resolution``. A pose on a wall pixel or off the plan (the plan's walls
    are a pixel or more thick, doors are sometimes drawn shut) takes the nearest room pixel's room; the record's
    extra field ``snap_m`` says how far that was (0 inside a room)."""
    if abs(floor.resolution - transform.resolution) > 1e-9 * transform.resolution:
        raise ValueError(f"floor drawn at {floor.resolution} m/px, transform fitted at {transform.resolution}")
    posed = list(scans)
    if not posed:
        return []
    poses = transform.poses(np.array([p for _, p in posed]))
    has_room = floor.room_index >= 0
    dist, (ri, ci) = ndimage.distance_transform_edt(~has_room, return_indices=True)
    h, w = floor.shape
    rows, cols = floor.world_to_pixel(poses[:, :2])
    rows = np.clip(rows, 0, h - 1)
    cols = np.clip(cols, 0, w - 1)
    room = floor.room_index[ri[rows, cols], ci[rows, cols]]
    off = floor.region_at(poses[:, :2]) < 0
    snap = np.where(off, dist[rows, cols] * floor.resolution, 0.0)
    cats = [r.category for r in floor.rooms]
    return [
        TruthRecord(t=float(scan.t), x=float(p[0]), y=float(p[1]), theta=float(p[2]), region=f"R{int(k) + 1}",
                    category=cats[int(k)], snap_m=round(float(s), 3))
        for (scan, _), p, k, s in zip(posed, poses, room, snap, strict=True)
    ]
