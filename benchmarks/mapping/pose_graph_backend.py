"""Pose-graph back-end benchmark on real 2D graphs (intel, CSAIL, M3500 from SE-Sync's data folder).

For each graph: batch Levenberg-Marquardt and Gauss-Newton (gtsam) from the odometry initial guess,
LM from a LAGO initial guess, and incremental iSAM2 adding vertices in order (each new vertex
initialised by composing its odometry edge onto the current estimate, as the mapper does), through
:class:`mapping.filter.pose_graph.PoseGraph`. Reports SE-Sync's Problem 1 objective
(:func:`mapping.filter.pose_graph_objective.se_sync_objective`) against the published optimum of SE-Sync
Table 1, g2o's χ², and wall time. Writes ``benchmarks/results/pose_graph_backend.{md,json}``.

Run: ``python -m benchmarks.mapping.pose_graph_backend [--data DIR]``
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import gtsam
import numpy as np

from benchmarks.data import data_root
from benchmarks.provenance import write_results
from mapping.config import PoseGraphConfig
from mapping.filter.pose_graph import from_g2o
from mapping.filter.pose_graph_objective import g2o_chi2, se_sync_objective
from mapping.io.g2o import G2OGraph, initial_from_odometry, read_g2o

REPO = Path(__file__).resolve().parents[2]

# SE-Sync (Rosen et al. 2019) Table 1, via the data folder's SOURCE.md.
PUBLISHED = {"intel": 52.35, "CSAIL": 31.70, "manhattan": 6432.0}
FILES = {"intel": "intel.g2o", "CSAIL": "CSAIL.g2o", "manhattan": "manhattan.g2o"}


def _factor_graph(g: G2OGraph, *, diagonal: bool = False, se_sync_weights: bool = False) -> gtsam.NonlinearFactorGraph:
    """The g2o graph as gtsam factors; ``diagonal`` keeps only the information's diagonal (LAGO needs it);
    ``se_sync_weights`` uses SE-Sync's isotropic weights ``diag(τ, τ, 2κ)`` (the quadratic form of its
    Problem 1 to second order, since ‖R_j − R_i R̃‖²_F = 4(1 − cos Δθ) ≈ 2Δθ²)."""
    fg = gtsam.NonlinearFactorGraph()
    first = g.ids()[0]
    # Gauge: a tight prior on the first pose; both objectives are invariant to it.
    fg.add(gtsam.PriorFactorPose2(first, gtsam.Pose2(0, 0, 0), gtsam.noiseModel.Isotropic.Sigma(3, 1e-6)))
    for e in g.edges:
        if se_sync_weights:
            tau = 2.0 / np.trace(np.linalg.inv(e.information[:2, :2]))
            # gtsam's error is ½ eᵀΩe, SE-Sync's has no ½: the factor 2 keeps the optimum identical.
            noise = gtsam.noiseModel.Diagonal.Precisions(np.array([tau, tau, 2.0 * e.information[2, 2]]))
        elif diagonal:
            noise = gtsam.noiseModel.Diagonal.Precisions(np.diag(e.information).copy())
        else:
            noise = gtsam.noiseModel.Gaussian.Information(e.information)
        fg.add(gtsam.BetweenFactorPose2(e.i, e.j, gtsam.Pose2(*e.measurement), noise))
    return fg


def _values(poses: dict[int, np.ndarray]) -> gtsam.Values:
    v = gtsam.Values()
    for k, p in poses.items():
        v.insert(k, gtsam.Pose2(*p))
    return v


def _poses(v: gtsam.Values, ids: list[int]) -> dict[int, np.ndarray]:
    out = {}
    for k in ids:
        p = v.atPose2(k)
        out[k] = np.array([p.x(), p.y(), p.theta()])
    return out


def _batch(g: G2OGraph, init: dict[int, np.ndarray], method: str) -> tuple[dict[int, np.ndarray], float, int]:
    fg = _factor_graph(g)
    t0 = time.perf_counter()
    if method == "SE-Sync weights LM":
        fg = _factor_graph(g, se_sync_weights=True)
    if method == "lago+LM":
        start = gtsam.lago.initialize(_factor_graph(g, diagonal=True))
    else:
        start = _values(init)
    if method == "GN":
        params = gtsam.GaussNewtonParams()
        params.setMaxIterations(100)
        params.setRelativeErrorTol(1e-10)
        opt = gtsam.GaussNewtonOptimizer(fg, start, params)
    else:
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(200)
        params.setRelativeErrorTol(1e-10)
        opt = gtsam.LevenbergMarquardtOptimizer(fg, start, params)
    try:
        res = opt.optimize()
    except RuntimeError:  # e.g. an indeterminate system when Gauss-Newton diverges
        return {}, time.perf_counter() - t0, -1
    return _poses(res, g.ids()), time.perf_counter() - t0, int(opt.iterations())


def _incremental(g: G2OGraph, factorization: str = "QR") -> tuple[dict[int, np.ndarray], float, int]:
    """iSAM2 through :func:`mapping.filter.pose_graph.from_g2o` (vertices in id order, one update each) plus
    five extra relinearisation passes; empty poses when iSAM2 throws (e.g. Cholesky on CSAIL)."""
    t0 = time.perf_counter()
    try:
        pg = from_g2o(g, config=PoseGraphConfig(factorization=factorization))
        pg.update(iterations=5)
    except RuntimeError:
        return {}, time.perf_counter() - t0, 0
    return pg.estimates(), time.perf_counter() - t0, len(pg)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=data_root() / "pose_graphs_2d" / "se_sync")
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "pose_graph_backend")
    args = ap.parse_args()
    rows = []
    for name, fname in FILES.items():
        g = read_g2o(args.data / fname)
        init = initial_from_odometry(g)
        runs = {"initial": (init, 0.0, 0)}
        for method in ("LM", "GN", "lago+LM", "SE-Sync weights LM"):
            runs[method] = _batch(g, init, method)
        runs["iSAM2 incremental"] = _incremental(g, "QR")
        runs["iSAM2 incremental (Cholesky)"] = _incremental(g, "CHOLESKY")
        for method, (p, secs, extra) in runs.items():
            ok = bool(p)
            f = se_sync_objective(g, p) if ok else float("nan")
            row = {
                "dataset": name, "poses": len(g.ids()), "edges": len(g.edges), "method": method,
                "se_sync_objective": f, "published_optimum": PUBLISHED[name],
                "relative_gap": (f - PUBLISHED[name]) / PUBLISHED[name] if ok else float("nan"),
                "g2o_chi2": g2o_chi2(g, p) if ok else float("nan"), "seconds": secs,
            }
            if method != "initial" and not method.startswith("iSAM2"):
                row["iterations"] = extra
            rows.append(row)
            print(f"{name:10s} {method:28s} F={f:12.4f} (pub {PUBLISHED[name]:g}) t={secs:7.3f}s", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"gtsam": getattr(gtsam, "__version__", "unknown"), "python": platform.python_version(),
            "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "unset"),
            "load_average_1min": round(os.getloadavg()[0], 2),
            "machine": platform.processor() or platform.machine()}
    write_results(args.out.with_suffix(".json"), {"meta": meta, "rows": rows}, indent=2)
    lines = [
        "# Pose-graph back end on real 2D graphs",
        "",
        "Objective: SE-Sync Problem 1, `Σ κ‖R_j − R_i R̃_ij‖²_F + τ‖t_j − t_i − R_i t̃_ij‖²` with `κ = I33`,",
        "`τ = 2 / trace(I_tt⁻¹)` (see `mapping/filter/pose_graph_objective.py`); published optimum from SE-Sync Table 1.",
        "SE-Sync's problem weights each edge isotropically (τ, κ) instead of by its full information matrix, so",
        "the optimum of g2o's χ² (what LM/GN/iSAM2 on the file's information minimise) is a different point and",
        "scores higher on SE-Sync's objective. `SE-Sync weights LM` minimises SE-Sync's problem itself",
        "(precisions diag(τ, τ, 2κ), its second-order form) and reaches the published optimum.",
        f"Produced by `benchmarks/mapping/pose_graph_backend.py` ({meta['machine']}, Python {meta['python']}, "
        f"OMP_NUM_THREADS={meta['OMP_NUM_THREADS']}, load average {meta['load_average_1min']} on a shared 2-core machine:",
        "wall times are indicative only).",
        "",
        "iSAM2 rows add one vertex (and its edges) per update, QR factorisation unless noted; a row with",
        "objective `nan` means the solver threw (Cholesky: indeterminate system on CSAIL's near-singular information).",
        "",
        "| dataset | poses | edges | method | SE-Sync objective | published | rel. gap | g2o χ² | time [s] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['dataset']} | {r['poses']} | {r['edges']} | {r['method']} | {r['se_sync_objective']:.4f} | "
            f"{r['published_optimum']:g} | {r['relative_gap']:+.2e} | {r['g2o_chi2']:.4f} | {r['seconds']:.3f} |"
        )
    write_results(args.out.with_suffix(".md"), "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
