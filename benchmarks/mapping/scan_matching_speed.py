"""Speed of the semantic-graph core: scan matching, overlap rows, bisection, pose-graph copies.

Scans are ray-cast (181 beams over 180°, 1 cm noise) in an 8×6 m room with furniture. The pose-graph
part builds a 1000-node odometry chain with a loop closure every 50 nodes, then times
``PoseGraph.copy`` (what resampling 10 particles costs), a replay rebuild, and marginals.
Writes ``benchmarks/results/scan_matching_speed.{md,json}``.

Run: ``python -m benchmarks.mapping.scan_matching_speed``
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from benchmarks.provenance import write_results
from mapping.config import ScanMatchConfig
from mapping.filter.laser_overlap import NodeScan, overlap_row
from mapping.filter.pose_graph import PoseGraph
from mapping.filter.regions import bisect
from mapping.filter.scan_matching import match_scans, prepare_reference
from mapping.geometry import between, compose

REPO = Path(__file__).resolve().parents[2]


def _box(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float, float, float]]:
    return [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]


SEGS = np.array(_box(0, 0, 8, 6) + _box(2.0, 3.0, 2.6, 3.5) + _box(5.5, 1.0, 5.8, 1.3), dtype=float)


def cast(pose: np.ndarray, rng: np.random.Generator, *, beams: int = 181) -> np.ndarray:
    """Ray-cast returns ``(m, 2)`` in the robot frame (segment intersection by 2D cross products)."""
    ang = pose[2] + np.linspace(-np.pi / 2, np.pi / 2, beams)
    d = np.column_stack([np.cos(ang), np.sin(ang)])
    p, e = SEGS[:, :2], SEGS[:, 2:] - SEGS[:, :2]
    w = p - pose[:2]
    den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = (w[None, :, 0] * e[None, :, 1] - w[None, :, 1] * e[None, :, 0]) / den
        u = (w[None, :, 0] * d[:, None, 1] - w[None, :, 1] * d[:, None, 0]) / den
    r = np.where((np.abs(den) > 1e-12) & (r > 1e-6) & (u >= 0) & (u <= 1), r, np.inf).min(axis=1)
    ok = r < 10.0
    r = r[ok] + rng.normal(0, 0.01, int(ok.sum()))
    a = ang[ok] - pose[2]
    return np.column_stack([r * np.cos(a), r * np.sin(a)])


def timeit(fn: Callable[[], object], *, repeat: int) -> float:
    """Median seconds per call over ``repeat`` calls (after one warm-up)."""
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def _on_fresh_copy(g: PoseGraph, fn: Callable[[PoseGraph], object], *, repeat: int = 10) -> float:
    """Median seconds of ``fn`` on a new copy each time, so no cache of an earlier call is hit."""
    times = []
    for _ in range(repeat):
        c = g.copy()
        t = time.perf_counter()
        fn(c)
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def main() -> None:
    rng = np.random.default_rng(0)
    res: dict[str, float] = {}
    a_pose = np.array([4.0, 2.5, 0.3])
    b_pose = compose(a_pose, [0.3, -0.2, np.deg2rad(5.0)])
    a, b = cast(a_pose, rng), cast(b_pose, rng)
    truth = between(a_pose, b_pose)
    ref = prepare_reference(a)
    icp_cfg = ScanMatchConfig(correlative="off")
    r = match_scans(ref, b, initial=np.zeros(3), config=icp_cfg)
    res["icp_error_m"] = float(np.hypot(*(r.pose[:2] - truth[:2])))
    res["icp_iterations"] = r.iterations
    res["icp_prepared_reference_us"] = 1e6 * timeit(lambda: match_scans(ref, b, initial=np.zeros(3), config=icp_cfg), repeat=300)
    res["icp_including_reference_build_us"] = 1e6 * timeit(
        lambda: match_scans(a, b, initial=np.zeros(3), config=icp_cfg), repeat=300
    )
    res["prepare_reference_us"] = 1e6 * timeit(lambda: prepare_reference(a), repeat=300)
    guess = compose(truth, [1.0, 1.0, np.deg2rad(28.0)])
    always = ScanMatchConfig(correlative="always")
    res["correlative_plus_icp_ms"] = 1e3 * timeit(lambda: match_scans(ref, b, initial=guess, config=always), repeat=20)
    res["correlative_first_call_with_field_build_ms"] = 1e3 * timeit(
        lambda: match_scans(a, b, initial=guess, config=always), repeat=10
    )

    # Overlap row and bisection at region sizes the mapper meets.
    poses = np.array([[1.0 + 0.12 * i, 1.0 + 0.08 * i, 0.05 * i] for i in range(50)])
    scans = [NodeScan(cast(p, rng)) for p in poses]
    res["overlap_row_50_nodes_ms"] = 1e3 * timeit(
        lambda: overlap_row(scans[:-1], poses[:-1], scans[-1], poses[-1], radius=0.1), repeat=20
    )
    for k in (20, 50, 200):
        w = rng.uniform(0, 1, (k, k))
        w = 0.5 * (w + w.T)
        res[f"bisect_{k}_nodes_ms"] = 1e3 * timeit(lambda w=w: bisect(w), repeat=20)

    # A 1000-node particle pose graph.
    g = PoseGraph()
    pose = np.zeros(3)
    g.add_node(0, pose)
    step_times = []
    for k in range(1, 1000):
        rel = np.array([1.0, 0.0, 0.1 if k % 10 == 0 else 0.0]) + rng.normal(0, [0.02, 0.02, 0.01])
        pose = compose(pose, rel)
        t = time.perf_counter()
        g.add_node(k, pose, odometry_from=k - 1, relative=rel)
        if k % 50 == 0:
            g.add_constraint(k - 50, k, between(g.initial[k - 50], pose) + rng.normal(0, 0.05, 3), sigmas=[0.05, 0.05, 0.02])
        g.update()
        step_times.append(time.perf_counter() - t)
    res["isam2_update_per_node_mean_ms"] = 1e3 * float(np.mean(step_times))
    res["isam2_update_per_node_max_ms"] = 1e3 * float(np.max(step_times))
    res["pose_graph_copy_1000_nodes_ms"] = 1e3 * timeit(g.copy, repeat=30)
    res["pose_graph_10_copies_1000_nodes_ms"] = 1e3 * timeit(lambda: [g.copy() for _ in range(10)], repeat=5)
    res["pose_graph_rebuild_replay_1000_nodes_ms"] = 1e3 * timeit(lambda: PoseGraph.rebuild(g.factors, g.initial), repeat=3)
    res["estimates_1000_nodes_ms"] = 1e3 * _on_fresh_copy(g, lambda c: c.estimates())
    res["marginal_covariance_last_node_ms"] = 1e3 * _on_fresh_copy(g, lambda c: c.marginal_covariance(999))
    res["marginal_covariance_middle_node_ms"] = 1e3 * _on_fresh_copy(g, lambda c: c.marginal_covariance(500))

    out = REPO / "benchmarks" / "results" / "scan_matching_speed"
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"python": platform.python_version(), "machine": platform.processor() or platform.machine(),
            "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "unset"),
            "load_average_1min": round(os.getloadavg()[0], 2)}
    write_results(out.with_suffix(".json"), {"meta": meta, "results": res}, indent=2)
    lines = [
        "# Speed of the semantic-graph core",
        "",
        "Median wall time per call; 181-beam ray-cast scans; pose graph of 1000 nodes with a loop closure",
        f"every 50. Produced by `benchmarks/mapping/scan_matching_speed.py` ({meta['machine']}, Python {meta['python']},",
        f"OMP_NUM_THREADS={meta['OMP_NUM_THREADS']}: OpenBLAS threads on this shared 2-core machine make",
        "dense eigensolvers 10-40x slower, e.g. bisect of 200 nodes ~3 ms single-threaded vs 40-80 ms threaded;",
        f"load average {meta['load_average_1min']} during the run).",
        "",
        "| quantity | value |",
        "|---|---|",
    ]
    lines += [f"| {k} | {v:.4g} |" for k, v in res.items()]
    write_results(out.with_suffix(".md"), "\n".join(lines) + "\n")
    for k, v in res.items():
        print(f"{k:45s} {v:10.4g}")


if __name__ == "__main__":
    # No options: --help prints what the benchmark does and writes.
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
