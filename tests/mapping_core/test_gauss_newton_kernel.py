"""ICP's compiled Gauss-Newton step gives numpy's step (its BLAS and LAPACK rounding), bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import ScanMatchConfig
from mapping.filter.gauss_newton_kernel import agrees_with_numpy, hessian_gradient, rotate, solve3
from mapping.filter.scan_matching import (
    _assess_sums,
    _gauss_newton_numpy,
    _gauss_newton_step,
    _linearise_numpy,
    prepare_reference,
)


def _points(shape: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` reference points: a noisy ring, a 0.1 m lattice (pairing ties) or a square room's walls."""
    if shape == "ring":
        ang = rng.uniform(0.0, 2 * np.pi, n)
        return np.c_[np.cos(ang), np.sin(ang)] * rng.uniform(1.0, 6.0) + rng.normal(0.0, 0.01, (n, 2))
    if shape == "lattice":
        return np.round(rng.uniform(-3.0, 3.0, (n, 2)), 1)
    t = rng.uniform(0.0, 4.0, n)
    side = rng.integers(0, 4, n)
    ref = np.where(side[:, None] % 2 == 0, np.c_[t, 4.0 * (side // 2)], np.c_[4.0 * (side // 2), t])
    return ref + rng.normal(0.0, 0.005, (n, 2))


def test_kernels_equal_numpys_bit_for_bit() -> None:
    """The rotation (of two points or more: icp_step leaves one to numpy), ``JᵀWJ`` / ``JᵀWe`` (1 to 1 500 rows:
    every dgemm block and dgemv tail) and the damped solve (general and normal matrices) are numpy's values, bit for
    bit, on this machine. Where this machine's BLAS sums in another order the mapper keeps numpy's step
    (``scan_matching._compiled_step``), and both tests skip."""
    if not agrees_with_numpy():
        pytest.skip("this machine's BLAS/LAPACK rounds otherwise than the kernels: ICP uses numpy's step here")
    rng = np.random.default_rng(7)
    for n in list(range(1, 20)) + [119, 120, 256, 257, 258, 400, 512, 513, 767, 1024, 1500]:
        cur = rng.normal(0.0, 4.0, (n, 2))
        th = rng.uniform(-np.pi, np.pi)
        c, s = float(np.cos(th)), float(np.sin(th))
        assert n == 1 or rotate(cur, c, s).tobytes() == (cur @ np.array([[c, -s], [s, c]]).T).tobytes()
        jac = rng.normal(size=(n, 3)) * rng.uniform(0.001, 20.0, 3)
        res, w = rng.normal(0.0, 0.03, n), rng.uniform(0.05, 1.0, n)
        hess, grad = hessian_gradient(jac, res, w)
        assert hess.tobytes() == (jac.T @ (w[:, None] * jac)).tobytes()
        assert grad.tobytes() == (jac.T @ (w * res)).tobytes()
    for i in range(2000):
        a = rng.normal(size=(3, 3))
        if i % 2:
            j = rng.normal(size=(int(rng.integers(3, 130)), 3)) * rng.uniform(0.001, 20.0, 3)
            a = j.T @ j + np.diag([1e-3, 1e-3, 1e-5])
        b = rng.normal(size=3)
        x, ok = solve3(a, b)
        assert ok and x.tobytes() == np.linalg.solve(a, b).tobytes()


@pytest.mark.parametrize("shape", ["ring", "lattice", "room"])
def test_icp_step_equals_numpys_bit_for_bit(shape: str) -> None:
    """The whole step (rotation, pairing, rows, products, damped solve) from the compiled call equals numpy's, or
    both give none; rings of wall-like points, a 0.1 m lattice (ties: the numpy path) and a room's walls."""
    if not agrees_with_numpy():
        pytest.skip("this machine's BLAS/LAPACK rounds otherwise than the kernels: ICP uses numpy's step here")
    cfg = ScanMatchConfig()
    rng = np.random.default_rng(["ring", "lattice", "room"].index(shape))
    for n in (3, 40, 600):
        ref = _points(shape, n, rng)
        reference = prepare_reference(ref, config=cfg)
        for _ in range(20):
            m = int(rng.integers(3, 300))
            cur = ref[rng.integers(0, n, m)] + rng.normal(0.0, 0.03, (m, 2))
            if shape == "lattice":
                cur = np.round(cur, 1)
            pose = rng.normal(0.0, [0.1, 0.1, 0.05])
            got, want = _gauss_newton_step(reference, cur, pose, cfg), _gauss_newton_numpy(reference, cur, pose, cfg)
            assert (got is None) == (want is None)
            if got is not None and want is not None:
                assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize("shape", ["ring", "lattice", "room"])
def test_assess_sums_equal_numpys_bit_for_bit(shape: str) -> None:
    """``_assess``'s compiled inliers (pairing within ``inlier_distance``, ``JᵀWJ``, ``mean(e²)``, ``Σ w e²``) equal
    the numpy pairing's and products, or the kernel leaves the pose to numpy (a tie): rings, a 0.1 m lattice, walls."""
    if not agrees_with_numpy():
        pytest.skip("this machine's BLAS/LAPACK rounds otherwise than the kernels: ICP uses numpy's step here")
    cfg = ScanMatchConfig()
    rng = np.random.default_rng(10 + ["ring", "lattice", "room"].index(shape))
    compiled = 0
    for n in (3, 40, 600):
        ref = _points(shape, n, rng)
        reference = prepare_reference(ref, config=cfg)
        for _ in range(20):
            m = int(rng.integers(2, 300))
            cur = ref[rng.integers(0, n, m)] + rng.normal(0.0, 0.03, (m, 2))
            if shape == "lattice":
                cur = np.round(cur, 1)
            pose = rng.normal(0.0, [0.03, 0.03, 0.01])
            got = _assess_sums(reference, cur, pose, cfg)
            if got is None:
                continue
            compiled += 1
            paired, lin = _linearise_numpy(reference, cur, pose, cfg, cfg.inlier_distance)
            assert got[0] == paired
            if lin is None:
                assert got[2] is None
                continue
            jac, res, w = lin
            assert got[1] == len(res) and got[2] is not None
            assert got[2].tobytes() == (jac.T @ (w[:, None] * jac)).tobytes()
            assert got[3] == np.mean(res**2) and got[4] == np.sum(w * res**2)
    assert compiled > 20
