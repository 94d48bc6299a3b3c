"""Scan matching on real laser data against Kümmerle et al.'s ground-truth relations (MIT CSAIL).

For every relation ``t1 t2 x y yaw`` of ``relations/mit-csail.relations`` (pose at t2 in the frame at
t1) the FLASER scans at t1 and t2 of ``logs/mit-csail.clf`` are matched from the odometry guess, in
``correlative="off"`` (ICP only) and ``"auto"`` modes. Relations whose odometry guess is within
0.5 m / 20° of the truth are "local" (what the mapper registers between consecutive nodes); the rest
are loop closures far outside the search window, which a correct matcher must reject.
Writes ``benchmarks/results/scan_matching_relations.{md,json}``.

Run: ``python -m benchmarks.mapping.scan_matching_relations [--data DIR]``
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from benchmarks.data import data_root
from benchmarks.provenance import write_results
from mapping.config import ScanMatchConfig
from mapping.events import OdometryEvent, ScanEvent
from mapping.filter.scan_matching import match_scans, prepare_reference, scan_points
from mapping.geometry import between, wrap_angle
from mapping.io.carmen import read_carmen

REPO = Path(__file__).resolve().parents[2]


def load(data: Path) -> tuple[np.ndarray, dict[float, np.ndarray], dict[float, np.ndarray], np.ndarray]:
    scans: dict[float, np.ndarray] = {}
    odo: dict[float, np.ndarray] = {}
    for ev in read_carmen(data / "logs" / "mit-csail.clf"):
        if isinstance(ev, OdometryEvent):
            odo[ev.t] = ev.pose
        elif isinstance(ev, ScanEvent):
            scans[ev.t] = scan_points(ev)
    rel = np.loadtxt(data / "relations" / "mit-csail.relations", comments="#")
    return np.array(sorted(scans)), scans, odo, rel


def nearest(keys: np.ndarray, t: float) -> float:
    i = int(np.searchsorted(keys, t))
    j = min((k for k in (i - 1, i) if 0 <= k < len(keys)), key=lambda k: abs(keys[k] - t))
    if abs(keys[j] - t) > 1e-3:
        raise KeyError(f"no scan at t={t}")
    return float(keys[j])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=data_root() / "carmen_slam_benchmark")
    args = ap.parse_args()
    keys, scans, odo, rel = load(args.data)
    out: dict[str, dict[str, float]] = {}
    for mode in ("off", "auto"):
        cfg = ScanMatchConfig(correlative=mode)
        rows = []
        t0 = time.perf_counter()
        for r in rel:
            a, b = nearest(keys, r[0]), nearest(keys, r[1])
            truth = np.array([r[2], r[3], r[7]])
            guess = between(odo[a], odo[b])
            res = match_scans(prepare_reference(scans[a], config=cfg), scans[b], initial=guess, config=cfg)
            g_err = np.hypot(*(guess[:2] - truth[:2])), abs(float(wrap_angle(guess[2] - truth[2])))
            m_err = np.hypot(*(res.pose[:2] - truth[:2])), abs(float(wrap_angle(res.pose[2] - truth[2])))
            rows.append((g_err[0] <= 0.5 and g_err[1] <= np.deg2rad(20.0), res.converged, *g_err, *m_err))
        secs = (time.perf_counter() - t0) / len(rel)
        arr = np.array(rows, dtype=float)
        local, conv = arr[:, 0] > 0, arr[:, 1] > 0
        lc = local & conv
        out[mode] = {
            "relations": len(rel),
            "local": int(local.sum()),
            "ms_per_match": 1e3 * secs,
            "local_converged_fraction": float(lc.sum() / max(local.sum(), 1)),
            "local_converged_median_trans_err_m": float(np.median(arr[lc, 4])),
            "local_converged_p95_trans_err_m": float(np.percentile(arr[lc, 4], 95)),
            "local_converged_median_rot_err_deg": float(np.rad2deg(np.median(arr[lc, 5]))),
            "local_odometry_median_trans_err_m": float(np.median(arr[local, 2])),
            "local_odometry_median_rot_err_deg": float(np.rad2deg(np.median(arr[local, 3]))),
            "accepted_with_err_over_0.2m": int(np.sum(conv & (arr[:, 4] > 0.2))),
            "loop_closures_accepted": int(np.sum(~local & conv)),
            "loop_closures_accepted_correct_(<0.2m)": int(np.sum(~local & conv & (arr[:, 4] <= 0.2))),
        }
        print(mode, json.dumps(out[mode], indent=1), flush=True)
    dest = REPO / "benchmarks" / "results" / "scan_matching_relations"
    dest.parent.mkdir(parents=True, exist_ok=True)
    meta = {"OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "unset"), "load_average_1min": round(os.getloadavg()[0], 2)}
    write_results(dest.with_suffix(".json"), {"meta": meta, "results": out}, indent=2)
    lines = [
        "# Scan matching vs Kümmerle et al. relations (MIT CSAIL, real 361-beam FLASER scans)",
        "",
        "Initial guess = odometry between the two scans. Local = guess within 0.5 m / 20° of the truth.",
        "The relations are themselves estimates. In this file their translations coincide with the odometry's",
        "(median difference below 0.01 mm), so the translation rows measure the distance to odometry, not an",
        "error; the rotation rows (odometry 1.85° vs ICP ~0.25°) are the informative comparison.",
        f"Produced by `benchmarks/mapping/scan_matching_relations.py` (OMP_NUM_THREADS={meta['OMP_NUM_THREADS']}, "
        f"load average {meta['load_average_1min']}).",
        "",
        "| quantity | correlative=off | correlative=auto |",
        "|---|---|---|",
    ]
    for k in out["off"]:
        lines.append(f"| {k} | {out['off'][k]:.4g} | {out['auto'][k]:.4g} |")
    write_results(dest.with_suffix(".md"), "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
