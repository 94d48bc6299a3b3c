"""One compiled Gauss-Newton step of the point-to-line ICP (:func:`mapping.filter.scan_matching._icp`), in numpy's
own rounding.

The numpy step is four library calls: the rotation ``cur @ Rᵀ`` and the Hessian ``Jᵀ (w J)`` (OpenBLAS's
``dgemm``), the gradient ``Jᵀ (w e)`` (``dgemv``) and the damped 3 × 3 solve (``np.linalg.solve``: LAPACK's
``dgesv``, OpenBLAS's own ``getf2`` / ``getrs``). Each costs a few microseconds of call overhead on arrays of 3 to
120 rows, which is most of an ICP iteration (issue-18 notes, session 18). Here the same operations run in one
compiled call, each in the order and rounding the library uses on this machine's OpenBLAS kernels (Haswell /
Zen):

- ``dgemm`` (the rotation, ``K = 2``; the Hessian, ``K = n``): every entry accumulated over ``k`` from 0 with fused
  multiply-adds (its micro-kernel), ``K`` split into blocks as its level-3 driver does (``GEMM_Q`` = 256; a rest
  below 2 · 256 halved, rounded up to ``GEMM_UNROLL_M`` = 4), the blocks' sums added in order.
- ``dgemv`` (``M = 3``, ``lda = 3``): plain products, four columns per step as two pairs,
  ``t += a₀x₀ + a₁x₁; t += a₂x₂ + a₃x₃``, the remainder one by one (its C tail for three rows, no fused operations).
- ``dgesv``: the left-looking LU with partial pivoting (``getf2``: the pivot the first of largest magnitude, the
  column below it scaled by the reciprocal ``1 / p``), then the unit-lower and upper triangular solves by columns
  (``trsv``: ``x_i = b_i / u_ii``, ``b_r += (−x_i) u_ri``).

A fused multiply-add is LLVM's ``llvm.fma.f64`` (one rounding), which numba has no name for. Other CPUs' OpenBLAS
kernels (AVX-512's small-matrix ``dgemm``, say) round otherwise: :func:`agrees_with_numpy` compares the kernels with
numpy on fixed problems once per process, and where they differ the caller keeps numpy's step
(``scan_matching._gauss_newton_numpy``). A pivot below ``DBL_MIN`` (where OpenBLAS's ``getf2`` neither swaps nor
scales) or a value that is not finite is also left to numpy.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic
from numpy.typing import NDArray

from mapping.filter.correlative_kernel import _pairwise_sum_in
from mapping.filter.icp_kernel import pair_and_linearise

GEMM_Q = 256  # OpenBLAS dgemm's K block (Haswell / Zen)
GEMM_UNROLL_M = 4
DBL_MIN = 2.2250738585072014e-308
STEP, FEW, NUMPY = 0, 1, 2  # icp_step's status: a step; fewer than 3 rows (ICP stops); numpy's step instead


@intrinsic
def _fma(typingctx, a, b, c):  # type: ignore[no-untyped-def]  # pragma: no cover
    """``a · b + c`` rounded once (LLVM's ``llvm.fma.f64``)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return sig, codegen


@njit(cache=True, nogil=True)
def rotate(cur: NDArray[np.float64], c: float, s: float) -> NDArray[np.float64]:  # pragma: no cover
    """``cur @ [[c, −s], [s, c]].T`` (two rows or more) as numpy's ``dgemm`` rounds it:
    ``(fma(y, −s, x c), fma(y, c, x s))``, each added to the zeroed output."""
    n = cur.shape[0]
    rp = np.empty((n, 2))
    for i in range(n):
        x, y = cur[i, 0], cur[i, 1]
        rp[i, 0] = 0.0 + _fma(y, -s, _fma(x, c, 0.0))  # the kernel's sum from +0.0, stored onto C = +0.0
        rp[i, 1] = 0.0 + _fma(y, c, _fma(x, s, 0.0))
    return rp


@njit(cache=True, nogil=True)
def hessian_gradient(jac: NDArray[np.float64], res: NDArray[np.float64], w: NDArray[np.float64],
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:  # pragma: no cover
    """``(jac.T @ (w[:, None] * jac), jac.T @ (w * res))`` in numpy's ``dgemm`` / ``dgemv`` order (module doc)."""
    n = jac.shape[0]
    hess = np.zeros((3, 3))
    ls = 0
    while ls < n:
        step = n - ls
        if step >= 2 * GEMM_Q:
            step = GEMM_Q
        elif step > GEMM_Q:
            step = ((step // 2 + GEMM_UNROLL_M - 1) // GEMM_UNROLL_M) * GEMM_UNROLL_M
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for k in range(ls, ls + step):
                    acc = _fma(jac[k, i], w[k] * jac[k, j], acc)
                hess[i, j] = hess[i, j] + acc
        ls += step
    grad = np.zeros(3)
    for i in range(3):
        t = 0.0
        k = 0
        while k + 4 <= n:
            t += jac[k, i] * (w[k] * res[k]) + jac[k + 1, i] * (w[k + 1] * res[k + 1])
            t += jac[k + 2, i] * (w[k + 2] * res[k + 2]) + jac[k + 3, i] * (w[k + 3] * res[k + 3])
            k += 4
        while k < n:
            t += jac[k, i] * (w[k] * res[k])
            k += 1
        grad[i] = 0.0 + t
    return hess, grad


@njit(cache=True, nogil=True)
def solve3(
    a_in: NDArray[np.float64], b_in: NDArray[np.float64],
) -> tuple[NDArray[np.float64], bool]:  # pragma: no cover
    """``np.linalg.solve(a, b)`` for a 3 × 3 ``a`` in LAPACK's (OpenBLAS's ``dgesv``) order; ``False`` (and no
    solution) where a pivot is below ``DBL_MIN`` or not finite: numpy's call decides those."""
    a = a_in.copy()
    piv = np.zeros(3, dtype=np.int64)
    for j in range(3):
        for i in range(j):  # earlier row swaps applied to column j
            ip = piv[i]
            if ip != i:
                t = a[i, j]
                a[i, j] = a[ip, j]
                a[ip, j] = t
        for i in range(1, j):  # the unit-lower solve on column j (dot products)
            d = 0.0
            for k in range(i):
                d += a[i, k] * a[k, j]
            a[i, j] -= d
        for r in range(j, 3):  # the rows below: b_r += −1 · Σ_k a_rk b_k (dgemv)
            if j > 0:
                t = 0.0
                for k in range(j):
                    t += a[r, k] * a[k, j]
                a[r, j] += -1.0 * t
        jp = j
        big = abs(a[j, j])
        for r in range(j + 1, 3):
            if abs(a[r, j]) > big:
                big = abs(a[r, j])
                jp = r
        p = a[jp, j]
        if not (abs(p) >= DBL_MIN) or not np.isfinite(p):
            return np.zeros(3), False
        piv[j] = jp
        inv = 1.0 / p
        if jp != j:
            for col in range(j + 1):
                t = a[j, col]
                a[j, col] = a[jp, col]
                a[jp, col] = t
        for r in range(j + 1, 3):
            a[r, j] = a[r, j] * inv
    b = b_in.copy()
    for i in range(3):
        ip = piv[i]
        if ip != i:
            t = b[i]
            b[i] = b[ip]
            b[ip] = t
    for i in range(3):
        for r in range(i + 1, 3):
            b[r] += (-b[i]) * a[r, i]
    for i in range(2, -1, -1):
        b[i] /= a[i, i]
        for r in range(i):
            b[r] += (-b[i]) * a[r, i]
    for i in range(3):
        if not np.isfinite(b[i]):
            return np.zeros(3), False
    return b, True


@njit(cache=True, nogil=True)
def icp_step(
    cur: NDArray[np.float64], c: float, s: float, tx: float, ty: float, pts: NDArray[np.float64],
    normals: NDArray[np.float64], normal_ok: NDArray[np.bool_], geom: NDArray[np.float64], start: NDArray[np.int64],
    order: NDArray[np.int64], max_dist: float, huber_delta: float,
) -> tuple[int, NDArray[np.float64]]:  # pragma: no cover
    """One Gauss-Newton step of ``_icp`` at the pose ``(tx, ty)`` with ``c, s = cos θ, sin θ``: the status
    (``STEP``; ``FEW`` when fewer than 3 points pair with a valid normal; ``NUMPY`` on a tie in the pairing or a
    pivot the kernel leaves to numpy) and the undamped-to-damped step ``−solve(H + diag(λ_t, λ_t, λ_r), g)``."""
    if cur.shape[0] < 2:  # numpy multiplies one row otherwise (not dgemm)
        return NUMPY, np.zeros(3)
    rp = rotate(cur, c, s)
    _, tied, jac, res, w = pair_and_linearise(rp, tx, ty, pts, normals, normal_ok, geom, start, order, max_dist,
                                              huber_delta)
    if tied:
        return NUMPY, np.zeros(3)
    if len(res) < 3:
        return FEW, np.zeros(3)
    hess, grad = hessian_gradient(jac, res, w)
    lam_t = 1e-3 * 0.5 * (hess[0, 0] + hess[1, 1]) + 1e-12
    lam_r = 1e-3 * hess[2, 2] + 1e-12
    hess[0, 0] += lam_t
    hess[1, 1] += lam_t
    hess[2, 2] += lam_r
    x, ok = solve3(hess, grad)
    if not ok:
        return NUMPY, np.zeros(3)
    return STEP, -x


@njit(cache=True, nogil=True)
def assess_sums(
    cur: NDArray[np.float64], c: float, s: float, tx: float, ty: float, pts: NDArray[np.float64],
    normals: NDArray[np.float64], normal_ok: NDArray[np.bool_], geom: NDArray[np.float64], start: NDArray[np.int64],
    order: NDArray[np.int64], max_dist: float, huber_delta: float,
) -> tuple[int, int, int, NDArray[np.float64], float, float]:  # pragma: no cover
    """``_assess``'s numpy part at the final pose (``c, s = cos θ, sin θ``) in one call: the status (``STEP``;
    ``FEW`` when fewer than 3 points pair with a valid normal; ``NUMPY`` on a tie in the pairing or one row, numpy's
    way then), the points paired within ``max_dist``, the rows (those with a valid normal), their Hessian
    ``Jᵀ (w J)`` and the sums ``Σ e²`` and ``Σ w e²`` in numpy's pairwise order (``np.mean(res ** 2)``'s and
    ``np.sum(w * res ** 2)``'s, :func:`mapping.filter.correlative_kernel._pairwise_sum_in`)."""
    if cur.shape[0] < 2:  # numpy multiplies one row otherwise (not dgemm)
        return NUMPY, 0, 0, np.zeros((3, 3)), 0.0, 0.0
    rp = rotate(cur, c, s)
    paired, tied, jac, res, w = pair_and_linearise(rp, tx, ty, pts, normals, normal_ok, geom, start, order, max_dist,
                                                   huber_delta)
    if tied:
        return NUMPY, paired, 0, np.zeros((3, 3)), 0.0, 0.0
    m = len(res)
    if m < 3:
        return FEW, paired, m, np.zeros((3, 3)), 0.0, 0.0
    hess, _ = hessian_gradient(jac, res, w)
    sq = np.empty(m)
    wsq = np.empty(m)
    for i in range(m):
        sq[i] = res[i] * res[i]  # res ** 2 (numpy squares by one product)
        wsq[i] = w[i] * sq[i]
    stack, vals = np.empty((64, 3), np.int64), np.empty(64)
    return STEP, paired, m, hess, _pairwise_sum_in(sq, 0, m, stack, vals), _pairwise_sum_in(wsq, 0, m, stack, vals)


@lru_cache(maxsize=1)
def agrees_with_numpy() -> bool:
    """Whether the kernels give numpy's bits on this machine (its BLAS and LAPACK kernels): fixed random problems
    of 1 to 1 300 rows (the ``dgemm`` blocks and the ``dgemv`` tails) and 3 × 3 solves, general and damped normal
    matrices. Checked once per process."""
    rng = np.random.default_rng(20261225)
    for n in (1, 2, 3, 4, 5, 7, 8, 9, 31, 120, 255, 256, 257, 300, 511, 512, 513, 777, 1300):
        cur = rng.normal(size=(n, 2)) * 5.0
        th = float(rng.uniform(-np.pi, np.pi))
        c, s = float(np.cos(th)), float(np.sin(th))
        if n > 1 and not np.array_equal(rotate(cur, c, s), cur @ np.array([[c, -s], [s, c]]).T):
            return False
        jac = rng.normal(size=(n, 3)) * rng.uniform(0.01, 10.0, size=3)
        res, w = rng.normal(size=n) * 0.05, rng.uniform(0.1, 1.0, size=n)
        hess, grad = hessian_gradient(jac, res, w)
        if not (np.array_equal(hess, jac.T @ (w[:, None] * jac)) and np.array_equal(grad, jac.T @ (w * res))):
            return False
    for i in range(200):
        a = rng.normal(size=(3, 3))
        if i % 2:
            j = rng.normal(size=(int(rng.integers(3, 150)), 3)) * rng.uniform(0.01, 10.0, size=3)
            a = j.T @ j + np.diag([1e-3, 1e-3, 1e-4])
        b = rng.normal(size=3)
        x, ok = solve3(a, b)
        if not ok or not np.array_equal(x, np.linalg.solve(a, b)):
            return False
    return True
