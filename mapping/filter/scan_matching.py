"""2D scan registration for node-to-node and region-edge constraints (ICRA 2014 §IV-A.2, §IV-B).

Two stages, both over plain numpy arrays:

1. Point-to-line ICP (Censi 2008's PL-ICP objective, Gauss-Newton on ``(x, y, θ)``): each current
   point ``p_i`` mapped by the pose, ``q_i = R p_i + t``, is paired with its nearest reference point
   ``r_j`` (``scipy.spatial.cKDTree``) and the residual is the distance to the reference's local line,
   ``e_i = n_jᵀ (q_i − r_j)`` with ``n_j`` the PCA normal of ``r_j``'s neighbours. Pairs farther than
   ``max_correspondence_distance`` are trimmed and the rest get Huber weights.
2. Correlative search (Olson, "Real-time correlative scan matching", ICRA 2009): the reference becomes
   a likelihood field ``exp(−d²/2σ²)``; every rotation in a window is scored over a grid of
   translations by two-level branch and bound (a max-pooled coarse field bounds the fine scores).
   It is used when the initial guess is too far off for ICP (``correlative='auto'``) and is followed
   by ICP.

The paper only says an edge is accepted "upon convergence of the scan-match routine"; here a match is
``converged`` when ICP's steps fell below tolerance AND the inlier fraction, the inlier RMSE and the
conditioning of the translational Hessian pass the thresholds of :class:`ScanMatchConfig`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage
from scipy.spatial import cKDTree

from mapping.config import ScanMatchConfig
from mapping.events import ScanEvent

FloatArray = NDArray[np.float64]

_DEFAULT = ScanMatchConfig()


@dataclass(frozen=True)
class ScanMatchResult:
    """Outcome of :func:`match_scans`.

    ``pose`` is the current scan's frame in the reference frame; ``fitness`` the fraction of current
    points within ``inlier_distance`` of a reference point; ``rmse`` the point-to-line RMSE of those
    inliers; ``information`` ``JᵀWJ / σ²`` — the Gauss-Newton Hessian of the final weighted problem
    divided by the residual variance ``σ² = max(Σwe²/(n−3), residual_std_floor²)`` (order x, y, θ).
    ``reason`` says why a match is not converged ("" when it is).
    """

    pose: FloatArray
    converged: bool
    fitness: float
    rmse: float
    iterations: int
    information: FloatArray
    conditioning: float = 0.0
    used_correlative: bool = False
    reason: str = ""

    @property
    def covariance(self) -> FloatArray:
        """``information⁻¹`` (pseudo-inverse, so a degenerate match gives large, not infinite, variances)."""
        return np.linalg.pinv(self.information)


@dataclass
class _LikelihoodField:
    origin: FloatArray  # world coordinates of cell (0, 0)
    fine: FloatArray  # (nx, ny) exp(-d²/2σ²)
    resolution: float
    factor: int  # k: the branch and bound's middle level has blocks of k × k fine cells, its top 2k × 2k
    _pooled: dict[int, FloatArray] = field(default_factory=dict, repr=False)

    def pooled(self, size: int) -> FloatArray:
        """``(nx, ny)``: max of ``fine`` over ``[i, i + size) × [j, j + size)`` (cells past the end count as 0), an upper
        bound on any fine score inside such a block; ``size`` a power of two or ``k`` times one. Built on first use."""
        if size == 1:
            return self.fine
        grid = self._pooled.get(size)
        if grid is None:
            half = size // 2 if size % 2 == 0 and size != self.factor else None
            below, r = (self.pooled(half), 2) if half else (self.fine, size)
            step = half or 1
            pad = np.pad(below, ((0, (r - 1) * step), (0, (r - 1) * step)))
            grid = _window_max(_window_max(pad, r, axis=0, step=step), r, axis=1, step=step)
            self._pooled[size] = grid
        return grid


@dataclass
class ReferenceScan:
    """A reference scan prepared once and reused: points, unit normals and their validity, KD-tree.

    Build with :func:`prepare_reference`; the KD-tree, the grid and the correlative likelihood field are built
    lazily (ICP pairs on the grid; the KD-tree serves the other nearest-neighbour queries).
    """

    points: FloatArray
    normals: FloatArray
    normal_ok: NDArray[np.bool_]
    config: ScanMatchConfig
    _tree: cKDTree | None = field(default=None, repr=False)
    _field: _LikelihoodField | None = field(default=None, repr=False)
    _grid: tuple[FloatArray, NDArray[np.int64], NDArray[np.int64]] | None = field(default=None, repr=False)

    @property
    def tree(self) -> cKDTree:
        """The points' KD-tree, built on first use."""
        if self._tree is None:
            self._tree = cKDTree(self.points)
        return self._tree

    def likelihood_field(self) -> _LikelihoodField:
        if self._field is None:
            self._field = _build_field(self.points, self.config)
        return self._field

    def grid(self) -> tuple[FloatArray, NDArray[np.int64], NDArray[np.int64]]:
        """The points' uniform grid for ICP's compiled pairing (:func:`mapping.filter.icp_kernel.build_grid`),
        built on first use."""
        if self._grid is None:
            from mapping.filter.icp_kernel import build_grid  # numba only in processes that run ICP

            self._grid = build_grid(np.ascontiguousarray(self.points))
        return self._grid


def scan_points(scan: ScanEvent) -> FloatArray:
    """The returned beams of ``scan`` as ``(m, 2)`` points in the robot base frame."""
    return scan.points(in_base=True)


def prepare_reference(points: ArrayLike, *, config: ScanMatchConfig | None = None) -> ReferenceScan:
    """PCA normals of a reference scan ``(N, 2)`` (its grid, KD-tree and likelihood field built on use), to reuse
    across many matches."""
    cfg = config or _DEFAULT
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    ref = ReferenceScan(points=pts, normals=np.zeros((0, 2)), normal_ok=np.zeros(0, dtype=bool), config=cfg)
    ref.normals, ref.normal_ok = _normals(pts, None, k=cfg.normal_neighbours, max_spread=cfg.normal_max_spread,
                                          grid=ref.grid if len(pts) else None)
    return ref


def _normals(
    pts: FloatArray, tree: cKDTree | None, *, k: int, max_spread: float,
    grid: Callable[[], tuple[FloatArray, NDArray[np.int64], NDArray[np.int64]]] | None = None,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Unit normals from the PCA of each point's ``k`` nearest neighbours within ``max_spread``.

    A normal is invalid where fewer than 3 neighbours are close enough or the neighbourhood is not
    line-like (eigenvalue ratio > 0.2, e.g. a corner or clutter): such points get no residual. ``tree``: the
    points' KD-tree (``None``: built where needed). ``grid``: the
    points' grid (:meth:`ReferenceScan.grid`), whose compiled k-nearest search (:func:`mapping.filter.icp_kernel.
    nearest_k`) replaces the KD-tree's query but where two neighbours tie in distance. The neighbourhood sums are
    compiled (:mod:`mapping.filter.normals_kernel`, bit for bit the numpy version's,
    :func:`_normals_numpy`) for up to ``normals_kernel.MAX_K`` neighbours.
    """
    n = len(pts)
    kk = min(k, n)
    if n < 3 or kk > 7:  # 7: normals_kernel.MAX_K (not imported here: numba only where it runs)
        return _normals_numpy(pts, cKDTree(pts) if tree is None else tree, k=k, max_spread=max_spread)
    # Imported here, as the correlative kernel is: numba only in processes that prepare a reference.
    from mapping.filter.normals_kernel import neighbourhood_moments

    if grid is None:
        d, idx = (cKDTree(pts) if tree is None else tree).query(pts, k=kk)
    else:  # the k nearest from the points' grid, compiled; rows with a tie between points from the KD-tree
        from mapping.filter.icp_kernel import nearest_k

        d, idx, tied = nearest_k(pts, *grid(), kk)
        if tied.any():
            rows = np.flatnonzero(tied)
            d[rows], idx[rows] = (cKDTree(pts) if tree is None else tree).query(pts[rows], k=kk)
    a, b, cc, ok = neighbourhood_moments(pts, idx, d, max_spread)
    phi = 0.5 * np.arctan2(2.0 * b, a - cc)
    normals = np.empty((n, 2))
    normals[:, 0] = -np.sin(phi)
    normals[:, 1] = np.cos(phi)
    return normals, ok


def _normals_numpy(
    pts: FloatArray, tree: cKDTree, *, k: int, max_spread: float
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """:func:`_normals` in numpy alone (any ``k``; the reference the compiled sums are tested against)."""
    n = len(pts)
    normals = np.zeros((n, 2))
    if n < 3:
        return normals, np.zeros(n, dtype=bool)
    kk = min(k, n)
    d, idx = tree.query(pts, k=kk)
    near = d <= max_spread
    cnt = near.sum(axis=1)
    nb = pts[idx]  # (n, k, 2)
    w = near.astype(float)
    mean = (nb * w[..., None]).sum(axis=1) / np.maximum(cnt, 1)[:, None]
    c = (nb - mean[:, None, :]) * w[..., None]
    a = (c[..., 0] ** 2).sum(axis=1)
    b = (c[..., 0] * c[..., 1]).sum(axis=1)
    cc = (c[..., 1] ** 2).sum(axis=1)
    # Principal axis of [[a, b], [b, cc]] in closed form; the normal is perpendicular to it.
    phi = 0.5 * np.arctan2(2.0 * b, a - cc)
    normals[:, 0] = -np.sin(phi)
    normals[:, 1] = np.cos(phi)
    half = 0.5 * (a + cc)
    rad = np.sqrt((0.5 * (a - cc)) ** 2 + b**2)
    lmax, lmin = half + rad, half - rad
    ok = (cnt >= 3) & (lmax > 0) & (lmin <= 0.2 * np.maximum(lmax, 1e-300))
    return normals, ok


def match_scans(
    reference: ArrayLike | ReferenceScan,
    current: ArrayLike,
    *,
    initial: ArrayLike,
    config: ScanMatchConfig | None = None,
) -> ScanMatchResult:
    """Register ``current`` ``(M, 2)`` to ``reference`` ``(N, 2)`` (or a prepared :class:`ReferenceScan`).

    ``initial`` is the guess of the current frame in the reference frame ``(x, y, θ)``.
    """
    cfg = config or (reference.config if isinstance(reference, ReferenceScan) else _DEFAULT)
    ref = reference if isinstance(reference, ReferenceScan) else prepare_reference(reference, config=cfg)
    cur = np.asarray(current, dtype=float).reshape(-1, 2)
    init = np.asarray(initial, dtype=float).reshape(3)
    if len(cur) < cfg.min_points or len(ref.points) < cfg.min_points or int(ref.normal_ok.sum()) < 3:
        return ScanMatchResult(
            pose=init.copy(), converged=False, fitness=0.0, rmse=math.inf, iterations=0,
            information=np.zeros((3, 3)), reason="too few points",
        )

    # 1. ICP from the initial guess unless the correlative search is forced.
    if cfg.correlative != "always":
        first = _icp(ref, cur, init, cfg)
        if first.converged or cfg.correlative == "off":
            return first
    else:
        first = None
    # 2. Correlative search around the guess, then ICP from its best pose.
    guess = correlative_search(ref, cur, initial=init, config=cfg)
    second = _icp(ref, cur, guess, cfg)
    second = ScanMatchResult(**{**second.__dict__, "used_correlative": True})
    if first is None or second.converged or second.fitness >= first.fitness:
        return second
    return first


def _icp(ref: ReferenceScan, cur: FloatArray, init: FloatArray, cfg: ScanMatchConfig) -> ScanMatchResult:
    """Gauss-Newton point-to-line ICP with trimming and Huber weights."""
    pose = init.copy()
    steps_converged = False
    it = 0
    before = np.full(3, np.inf)  # the pose two iterations back
    compiled = _compiled_step()
    for it in range(1, cfg.max_iterations + 1):
        delta = _gauss_newton_step(ref, cur, pose, cfg) if compiled else _gauss_newton_numpy(ref, cur, pose, cfg)
        if delta is None:
            break
        # Trust region: never move further than the correspondence gate in one step.
        step = math.hypot(delta[0], delta[1])
        if step > cfg.max_correspondence_distance:
            delta[:2] *= cfg.max_correspondence_distance / step
        delta[2] = min(max(float(delta[2]), -0.2), 0.2)  # np.clip's value (NaN and -0.0 alike), without its overhead
        last, pose = pose, pose + delta
        pose[2] = math.atan2(math.sin(pose[2]), math.cos(pose[2]))
        if math.hypot(delta[0], delta[1]) < cfg.translation_tolerance and abs(delta[2]) < cfg.rotation_tolerance:
            steps_converged = True
            break
        # A two-cycle (nearest neighbours flipping back and forth, seen on MIT CSAIL scans) is as
        # converged as it gets: stop when the pose returns to where it was two iterations ago.
        back = pose - before
        if math.hypot(back[0], back[1]) < cfg.translation_tolerance and abs(math.remainder(back[2], math.tau)) < cfg.rotation_tolerance:
            steps_converged = True
            break
        before = last
    return _assess(ref, cur, pose, it, steps_converged, cfg)


def _compiled_step() -> bool:
    """Whether ICP's Gauss-Newton step runs compiled (:mod:`mapping.filter.gauss_newton_kernel`): where its kernels
    reproduce this machine's numpy (BLAS / LAPACK) bits, checked once per process."""
    from mapping.filter.gauss_newton_kernel import agrees_with_numpy  # numba only in processes that run ICP

    return agrees_with_numpy()


def _gauss_newton_step(
    ref: ReferenceScan, cur: FloatArray, pose: FloatArray, cfg: ScanMatchConfig,
) -> FloatArray | None:
    """:func:`_gauss_newton_numpy`'s step in one compiled call (its rotation, pairing, ``JᵀWJ``, ``JᵀWe`` and solve,
    numpy's bits: :mod:`mapping.filter.gauss_newton_kernel`); numpy's own where the pairing ties or a pivot is left
    to LAPACK."""
    from mapping.filter.gauss_newton_kernel import FEW, STEP, icp_step

    geom, start, order = ref.grid()
    status, delta = icp_step(cur, math.cos(pose[2]), math.sin(pose[2]), float(pose[0]), float(pose[1]), ref.points,
                             ref.normals, ref.normal_ok, geom, start, order, float(cfg.max_correspondence_distance),
                             float(cfg.huber_delta))
    if status == STEP:
        return delta
    return None if status == FEW else _gauss_newton_numpy(ref, cur, pose, cfg)


def _gauss_newton_numpy(
    ref: ReferenceScan, cur: FloatArray, pose: FloatArray, cfg: ScanMatchConfig,
) -> FloatArray | None:
    """The damped Gauss-Newton step of ICP at ``pose`` (``None``: fewer than 3 rows, or a singular system)."""
    _, lin = _linearise(ref, cur, pose, cfg, cfg.max_correspondence_distance)
    if lin is None:
        return None
    jac, res, w = lin
    hess = jac.T @ (w[:, None] * jac)
    grad = jac.T @ (w * res)
    # Tikhonov damping at 0.1 % of the mean curvature of each block: negligible when the problem
    # is well posed, but along a corridor's unobservable axis it keeps the pose at the guess
    # instead of taking a huge Gauss-Newton step (seen on MIT CSAIL scans without it).
    lam_t = 1e-3 * 0.5 * (hess[0, 0] + hess[1, 1]) + 1e-12
    lam_r = 1e-3 * hess[2, 2] + 1e-12
    damped = hess.copy()  # hess + diag(lam_t, lam_t, lam_r), without building the diagonal matrix
    damped[0, 0] += lam_t
    damped[1, 1] += lam_t
    damped[2, 2] += lam_r
    try:
        return -np.linalg.solve(damped, grad)
    except np.linalg.LinAlgError:
        return None


def _linearise(
    ref: ReferenceScan, cur: FloatArray, pose: FloatArray, cfg: ScanMatchConfig, max_dist: float,
) -> tuple[int, tuple[FloatArray, FloatArray, FloatArray] | None]:
    """The number of points paired within ``max_dist`` of a reference point at ``pose``, and the Jacobian
    ``(n, 3)``, residuals ``(n,)`` and Huber weights of those paired with a valid normal (``None`` for fewer than
    3). The pairing and the rows are compiled
    (:mod:`mapping.filter.icp_kernel`, bit for bit :func:`_linearise_numpy`'s); the rotation stays numpy's."""
    from mapping.filter.icp_kernel import pair_and_linearise  # numba only in processes that run ICP

    c, s = math.cos(pose[2]), math.sin(pose[2])
    rotated = cur @ np.array([[c, -s], [s, c]]).T  # numpy's product (its BLAS may fuse multiply-adds)
    geom, start, order = ref.grid()
    paired, tied, jac, res, w = pair_and_linearise(
        rotated, float(pose[0]), float(pose[1]), ref.points, ref.normals, ref.normal_ok, geom, start, order,
        float(max_dist), float(cfg.huber_delta))
    if tied:  # two reference points at exactly the same distance: the KD-tree's choice, as the numpy version's
        return _linearise_numpy(ref, cur, pose, cfg, max_dist)
    return paired, (None if len(res) < 3 else (jac, res, w))


def _linearise_numpy(
    ref: ReferenceScan, cur: FloatArray, pose: FloatArray, cfg: ScanMatchConfig, max_dist: float,
) -> tuple[int, tuple[FloatArray, FloatArray, FloatArray] | None]:
    """:func:`_linearise` in numpy and the KD-tree alone (the reference the compiled pairing is tested against)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    rot = np.array([[c, -s], [s, c]])
    rp = cur @ rot.T  # rotated current points
    q = rp + pose[:2]
    d, idx = ref.tree.query(q, k=1, distance_upper_bound=max_dist)
    rows = np.flatnonzero(np.isfinite(d))  # the paired points, as indices (one boolean mask costs as much as a take)
    paired = len(rows)
    rows = rows[ref.normal_ok[idx[rows]]]
    if len(rows) < 3:
        return paired, None
    j = idx[rows]
    nrm = ref.normals[j]
    res = np.einsum("ij,ij->i", nrm, q[rows] - ref.points[j])
    # d q / d θ = R' p = (−(R p)_y, (R p)_x); the Jacobian filled in place (column_stack cost a third of the call)
    rk = rp[rows]
    dq = np.empty_like(rk)
    np.negative(rk[:, 1], out=dq[:, 0])
    dq[:, 1] = rk[:, 0]
    jac = np.empty((len(j), 3))
    jac[:, :2] = nrm
    np.einsum("ij,ij->i", nrm, dq, out=jac[:, 2])
    a = np.abs(res)
    w = np.where(a <= cfg.huber_delta, 1.0, cfg.huber_delta / np.maximum(a, 1e-12))
    return paired, (jac, res, w)


def _assess(
    ref: ReferenceScan, cur: FloatArray, pose: FloatArray, iterations: int, steps_converged: bool,
    cfg: ScanMatchConfig,
) -> ScanMatchResult:
    """Fitness, inlier RMSE, information and the convergence verdict at the final pose. Its pairing, Hessian and
    sums in one compiled call where ICP's step runs compiled (:func:`_assess_sums`), else numpy's."""
    sums = _assess_sums(ref, cur, pose, cfg) if _compiled_step() else None
    if sums is None:
        paired, lin = _linearise(ref, cur, pose, cfg, cfg.inlier_distance)  # the inliers and their rows, one pairing
        if lin is not None:
            jac, res, w = lin
            n = len(res)
            sums = paired, n, jac.T @ (w[:, None] * jac), float(np.mean(res**2)), float(np.sum(w * res**2))
        else:
            sums = paired, 0, None, 0.0, 0.0
    paired, n, hess, mean_sq, sum_wsq = sums
    fitness = paired / len(cur)
    if hess is None:
        return ScanMatchResult(
            pose=pose, converged=False, fitness=fitness, rmse=math.inf, iterations=iterations,
            information=np.zeros((3, 3)), reason="no correspondences at the final pose",
        )
    rmse = math.sqrt(mean_sq)  # np.sqrt's value: both correctly rounded
    var = max(sum_wsq / max(n - 3, 1), cfg.residual_std_floor**2)
    info = hess / var
    ev = np.linalg.eigvalsh(hess[:2, :2])
    conditioning = float(ev[0] / ev[1]) if ev[1] > 0 else 0.0
    reasons = []
    if not steps_converged:
        reasons.append(f"no convergence in {cfg.max_iterations} iterations")
    if fitness < cfg.min_fitness:
        reasons.append(f"fitness {fitness:.2f} < {cfg.min_fitness:.2f}")
    if rmse > cfg.max_rmse:
        reasons.append(f"rmse {rmse:.3f} m > {cfg.max_rmse:.3f} m")
    if conditioning < cfg.min_conditioning:
        reasons.append(f"degenerate (conditioning {conditioning:.4f})")
    return ScanMatchResult(
        pose=pose, converged=not reasons, fitness=fitness, rmse=rmse, iterations=iterations,
        information=0.5 * (info + info.T), conditioning=conditioning, reason="; ".join(reasons),
    )


def _assess_sums(
    ref: ReferenceScan, cur: FloatArray, pose: FloatArray, cfg: ScanMatchConfig,
) -> tuple[int, int, FloatArray | None, float, float] | None:
    """:func:`_assess`'s inliers at ``pose`` from one compiled call (:func:`mapping.filter.gauss_newton_kernel.
    assess_sums`, numpy's bits): the points paired within ``inlier_distance``, the rows with a valid normal, their
    Hessian ``Jᵀ (w J)`` (``None`` for fewer than 3 rows), ``mean(e²)`` and ``Σ w e²``; ``None`` where numpy's way
    decides (a tie in the pairing, one point)."""
    from mapping.filter.gauss_newton_kernel import FEW, NUMPY, assess_sums

    geom, start, order = ref.grid()
    status, paired, n, hess, sum_sq, sum_wsq = assess_sums(
        cur, math.cos(pose[2]), math.sin(pose[2]), float(pose[0]), float(pose[1]), ref.points, ref.normals,
        ref.normal_ok, geom, start, order, float(cfg.inlier_distance), float(cfg.huber_delta))
    if status == NUMPY:
        return None
    if status == FEW:
        return paired, n, None, 0.0, 0.0
    return paired, n, hess, sum_sq / n, sum_wsq  # np.mean's value: its pairwise sum divided by the count


def without_weak_axis(information: ArrayLike) -> FloatArray:
    """``information`` (3 × 3, x y θ) with its weakest translational direction taken out: ``Pᵀ I P`` with ``P`` the
    projector off the translational Hessian's smallest eigenvector. A degenerate match's information along a
    corridor comes from the noise of the walls' normals, not from the walls; removing it leaves that axis to a
    prior (:func:`fuse_with_prior`)."""
    info = np.asarray(information, dtype=float).reshape(3, 3)
    _, vec = np.linalg.eigh(0.5 * (info[:2, :2] + info[:2, :2].T))
    v = np.array([vec[0, 0], vec[1, 0], 0.0])
    proj = np.eye(3) - np.outer(v, v)
    out = proj.T @ info @ proj
    return 0.5 * (out + out.T)


def fuse_with_prior(
    pose: ArrayLike, information: ArrayLike, prior: ArrayLike, prior_sigmas: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """A match's ``pose`` and ``information`` (3 × 3) combined with an independent prior (pose and sigmas, e.g.
    the odometry of a consecutive edge): ``(pose, covariance)`` of the product of the two Gaussians, linearised at
    ``pose`` (the prior's angle taken within π of it). Along an axis the match does not observe (a corridor) the
    result follows the prior, elsewhere the match."""
    x = np.asarray(pose, dtype=float).reshape(3)
    info_m = np.asarray(information, dtype=float).reshape(3, 3)
    s = np.asarray(prior_sigmas, dtype=float).reshape(3)
    if (s <= 0).any():
        raise ValueError("prior_sigmas: must be positive")
    info_p = np.diag(1.0 / s**2)
    d = np.asarray(prior, dtype=float).reshape(3) - x
    d[2] = math.remainder(float(d[2]), math.tau)
    cov = np.linalg.inv(info_m + info_p)
    out = x + cov @ (info_p @ d)
    out[2] = math.remainder(float(out[2]), math.tau)
    return out, 0.5 * (cov + cov.T)


# --- correlative search (Olson 2009) -----------------------------------------------------------


def _build_field(pts: FloatArray, cfg: ScanMatchConfig) -> _LikelihoodField:
    """Likelihood field of the reference on a grid padded by the window; its max-pooled levels are built on demand."""
    res = cfg.search_resolution
    margin = 3.0 * cfg.search_sigma + res
    lo = pts.min(axis=0) - margin
    hi = pts.max(axis=0) + margin
    shape = tuple(int(v) for v in np.ceil((hi - lo) / res).astype(int) + 1)
    free = np.ones(shape, dtype=bool)
    ij = np.floor((pts - lo) / res).astype(int)
    free[ij[:, 0], ij[:, 1]] = False
    dist = ndimage.distance_transform_edt(free) * res
    fine = np.exp(-0.5 * (dist / cfg.search_sigma) ** 2)
    # A zero border (3 sigma from any point, so it changes no score) lets _lookup clip indices instead
    # of masking them: a point off the grid lands on the border and scores 0.
    fine[[0, -1], :] = 0.0
    fine[:, [0, -1]] = 0.0
    return _LikelihoodField(origin=lo, fine=fine, resolution=res, factor=cfg.search_coarse_factor)


def _window_max(a: FloatArray, k: int, *, axis: int, step: int = 1) -> FloatArray:
    """``out[i] = max(a[i], a[i + step], …, a[i + (k − 1)·step])`` along ``axis`` (length shrinks by
    ``(k − 1)·step``): ``k − 1`` shifted maxima, the same values as a sliding-window max, about 20x faster."""
    n = a.shape[axis] - (k - 1) * step

    def shifted(d: int) -> FloatArray:
        index = [slice(None)] * a.ndim
        index[axis] = slice(d * step, d * step + n)
        return a[tuple(index)]

    out = shifted(0).copy()
    for d in range(1, k):
        np.maximum(out, shifted(d), out=out)
    return out


_BATCH = 32  # correlative-search blocks opened per vectorised step
_GATHER = 300_000  # field cells gathered per step when bounding all blocks


def _lookup(grid: FloatArray, ix: NDArray[np.int64], iy: NDArray[np.int64]) -> FloatArray:
    """``grid[ix, iy]`` with off-grid cells read from the border (zero on the fine grid; on the coarse grid any
    border value is still an upper bound of the zero it stands for)."""
    nx, ny = grid.shape
    # One flat np.take: same values as grid[clip(ix), clip(iy)], about 5x faster than 2-D fancy indexing.
    flat = np.clip(ix, 0, nx - 1) * ny + np.clip(iy, 0, ny - 1)  # ix, iy may broadcast against each other
    return np.take(grid.reshape(-1), flat)


def correlative_search(
    reference: ArrayLike | ReferenceScan,
    current: ArrayLike,
    *,
    initial: ArrayLike,
    config: ScanMatchConfig | None = None,
    engine: str = "compiled",
) -> FloatArray:
    """Best pose ``(3,)`` of ``current`` on the reference's likelihood field, searched exhaustively
    over the window around ``initial`` (rotations step by step; translations by branch and bound).

    ``engine="compiled"`` runs the branch and bound in :mod:`mapping.filter.correlative_kernel` (numba);
    ``"numpy"`` the vectorised version below, kept as its reference: both return the same pose bit for bit."""
    cfg = config or (reference.config if isinstance(reference, ReferenceScan) else _DEFAULT)
    ref = reference if isinstance(reference, ReferenceScan) else prepare_reference(reference, config=cfg)
    cur = np.asarray(current, dtype=float).reshape(-1, 2)
    init = np.asarray(initial, dtype=float).reshape(3)
    fld = ref.likelihood_field()
    res, k = fld.resolution, fld.factor
    half = int(math.ceil(cfg.search_window_xy / res))
    n_th = int(math.floor(cfg.search_window_theta_deg / cfg.search_step_theta_deg))
    thetas = init[2] + np.deg2rad(cfg.search_step_theta_deg) * np.arange(-n_th, n_th + 1)
    # Integer cell of every rotated point at the window centre, per rotation: (n_theta, M).
    c, s = np.cos(thetas)[:, None], np.sin(thetas)[:, None]
    wx = c * cur[None, :, 0] - s * cur[None, :, 1] + init[0]
    wy = s * cur[None, :, 0] + c * cur[None, :, 1] + init[1]
    ix0 = np.floor((wx - fld.origin[0]) / res).astype(np.int64)
    iy0 = np.floor((wy - fld.origin[1]) / res).astype(np.int64)
    # Multi-level branch and bound (Olson 2009 §IV): blocks of 2k × 2k offsets are bounded exhaustively, by the
    # sum over the points of the field max-pooled over such a block; a block that can still beat the best fine
    # score opens into 2 × 2 blocks of k × k, those into blocks of k/2 (k even) and those into their fine cells.
    # Blocks open best bound first, a batch at a time, depth first (a good fine score early prunes the most); the
    # result is the exhaustive optimum. Measured on 228 region matches of a tour: 1.4-1.5x faster than bounding
    # every k × k block, the same poses (docs/semantic-graph-core.md).
    sizes = (2 * k, k, k // 2, 1) if k % 2 == 0 and k > 2 else (2 * k, k, 1)
    starts = np.arange(-half, half + 1, sizes[0])  # first fine offset of each top block
    if engine == "compiled":
        # Imported here: numba and the compiled code cost ~100 MB, only in processes that really search.
        from mapping.filter.correlative_kernel import branch_and_bound

        grids = tuple(np.ascontiguousarray(fld.pooled(size)) for size in sizes)
        ti_, ox_, oy_ = branch_and_bound(grids, np.array(sizes, dtype=np.int64), ix0, iy0, starts, half, n_th)
        return np.array([init[0] + ox_ * res, init[1] + oy_ * res, math.atan2(math.sin(thetas[ti_]), math.cos(thetas[ti_]))])
    if engine != "numpy":
        raise ValueError(f"engine must be 'compiled' or 'numpy', not {engine!r}")
    nx, ny = fld.fine.shape
    cx = np.clip(ix0[:, :, None] + starts[None, None, :], 0, nx - 1).transpose(0, 2, 1) * ny  # (n_theta, B, M)
    cy = np.clip(iy0[:, :, None] + starts[None, None, :], 0, ny - 1).transpose(0, 2, 1)
    top_flat = fld.pooled(sizes[0]).reshape(-1)
    bounds = np.empty((len(thetas), len(starts), len(starts)))
    step = max(1, _GATHER // (len(starts) ** 2 * max(len(cur), 1)))  # a few rotations at a time: cache-sized gathers
    for t0 in range(0, len(thetas), step):
        flat = cx[t0 : t0 + step, :, None, :] + cy[t0 : t0 + step, None, :, :]
        bounds[t0 : t0 + step] = np.take(top_flat, flat).sum(axis=-1)
    order = np.argsort(bounds, axis=None, kind="stable")[::-1]
    ti, bi, bj = np.unravel_index(order, bounds.shape)
    # Depth-first stack of block lists, each sorted by bound (descending): (level, rotation, x0, y0, bound, next).
    stack = [[0, ti, starts[bi], starts[bj], bounds.ravel()[order], 0]]
    best_score, best = -1.0, (n_th, 0, 0)
    while stack:
        entry = stack[-1]
        lvl, bt, bx, by, bb, pos = entry
        if pos >= len(bb) or bb[pos] <= best_score:
            stack.pop()
            continue
        end = pos + _BATCH
        sel = slice(pos, end)
        entry[5] = end
        keep = bb[sel] > best_score
        t_, x_, y_ = bt[sel][keep], bx[sel][keep], by[sel][keep]
        size, r = sizes[lvl + 1], sizes[lvl] // sizes[lvl + 1]
        offs = size * np.arange(r)
        ox = x_[:, None] + offs[None, :]  # (b, r) first offsets of the children
        oy = y_[:, None] + offs[None, :]
        fx = ix0[t_][:, None, None, :] + ox[:, :, None, None]
        fy = iy0[t_][:, None, None, :] + oy[:, None, :, None]
        scores = _lookup(fld.pooled(size), fx, fy).sum(axis=-1)  # (b, r, r)
        scores[(ox > half)[:, :, None] | (oy > half)[:, None, :]] = -1.0  # children beyond the window
        if size == 1:  # fine cells: exact scores
            i, a_, b_ = np.unravel_index(int(np.argmax(scores)), scores.shape)
            if scores[i, a_, b_] > best_score:
                best_score, best = float(scores[i, a_, b_]), (int(t_[i]), int(ox[i, a_]), int(oy[i, b_]))
            continue
        flat_scores = scores.ravel()
        nxt = np.argsort(flat_scores, kind="stable")[::-1]
        nxt = nxt[flat_scores[nxt] > best_score]
        i, a_, b_ = np.unravel_index(nxt, scores.shape)
        stack.append([lvl + 1, t_[i], ox[i, a_], oy[i, b_], flat_scores[nxt], 0])
    ti_, ox_, oy_ = best
    return np.array([init[0] + ox_ * res, init[1] + oy_ * res, math.atan2(math.sin(thetas[ti_]), math.cos(thetas[ti_]))])
