"""ICP's compiled pairing and linearisation give the numpy and KD-tree version's rows, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import ScanMatchConfig
from mapping.filter.scan_matching import _linearise, _linearise_numpy, _normals_numpy, prepare_reference


@pytest.mark.parametrize("shape", ["ring", "lattice", "wide"])
def test_linearise_equals_numpys_bit_for_bit(shape: str) -> None:
    """Rings of wall-like points, clouds on a 0.1 m lattice (ties, exact zeros) and a wide sparse cloud (the grid's
    cell grows); current points near the reference and scattered, at the ICP gate, the inlier gate and a wide one."""
    cfg = ScanMatchConfig()
    rng = np.random.default_rng(["ring", "lattice", "wide"].index(shape))
    for n in (3, 40, 600):
        if shape == "ring":
            ang = rng.uniform(0.0, 2 * np.pi, n)
            ref = np.c_[np.cos(ang), np.sin(ang)] * rng.uniform(1.0, 6.0) + rng.normal(0.0, 0.01, (n, 2))
        elif shape == "lattice":
            ref = np.round(rng.uniform(-3.0, 3.0, (n, 2)), 1)
        else:
            ref = rng.uniform(-500.0, 500.0, (n, 2))
        reference = prepare_reference(ref, config=cfg)
        for near in (True, False):
            cur = ref[rng.integers(0, n, 120)] + rng.normal(0.0, 0.05, (120, 2)) if near else rng.uniform(-4, 4, (120, 2))
            if shape == "lattice":
                cur = np.round(cur, 1)
            pose = rng.normal(0.0, [0.1, 0.1, 0.05])
            for max_dist in (cfg.max_correspondence_distance, cfg.inlier_distance, 2.0):
                paired, lin = _linearise(reference, cur, pose, cfg, max_dist)
                want_paired, want_lin = _linearise_numpy(reference, cur, pose, cfg, max_dist)
                assert paired == want_paired
                assert (lin is None) == (want_lin is None)
                if lin is not None and want_lin is not None:
                    for got, want in zip(lin, want_lin):
                        assert got.shape == want.shape and got.tobytes() == want.tobytes()


@pytest.mark.parametrize("k", [3, 5, 7])
@pytest.mark.parametrize("lattice", [False, True])
def test_grid_normals_equal_kdtrees_bit_for_bit(k: int, lattice: bool) -> None:
    """The reference normals from the grid's k nearest (prepare_reference) are the KD-tree query's, bit for bit:
    random clouds, and clouds on a 0.1 m lattice, whose many equal distances the KD-tree breaks its own way."""
    rng = np.random.default_rng(10 * k + lattice)
    cfg = ScanMatchConfig(normal_neighbours=k)
    for n in (3, 4, 40, 600):
        pts = rng.normal(0.0, rng.uniform(0.1, 4.0), (n, 2))
        if lattice:
            pts = np.round(pts, 1)
        ref = prepare_reference(pts, config=cfg)
        want_normals, want_ok = _normals_numpy(ref.points, ref.tree, k=k, max_spread=cfg.normal_max_spread)
        assert ref.normals.tobytes() == want_normals.tobytes()
        assert np.array_equal(ref.normal_ok, want_ok)
