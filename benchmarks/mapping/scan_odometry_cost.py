"""Where the laser odometry's time goes (``nodes.scan_odometry``, issue 18): its CPU alone, per node, on a real log's
first N nodes, and a hash of what it computed.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.scan_odometry_cost [--logs intel,fr-clinic] [--nodes 200]
        [--variant NAME:SECTION.FIELD=VALUE,...] [--reps 3] [--profile] [--out PATH]

The scans and nodes reach a :class:`~mapping.filter.laser_odometry.ScanOdometry` as the node store feeds them
(:meth:`NodeStore.add_node` / ``add_posed_scan``; the log read and the nodes built beforehand, no filter). Per log
and variant (the first is the option's defaults; each ``--variant`` adds its own ``--set`` items): the best CPU of
``--reps`` passes (``time.process_time``), registered scans and wheel fallbacks, the median cloud size, a hash of
every tracked pose and node edge guess (two code versions that print the same hash computed the same), and the
node edge guesses' distance from the first variant's. ``--profile`` adds one pass under cProfile: the own and
cumulative time of the scan matcher's parts (its proportions, not its absolute times: the profiler adds a
per-call cost). Writes benchmarks/results/scan_odometry_cost.{json,md}.
"""

from __future__ import annotations

import argparse
import cProfile
import hashlib
import pstats
import time
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from benchmarks.cli import config_overrides
from benchmarks.data import data_root
from benchmarks.mapping.slam_relations import LOGS
from benchmarks.provenance import write_results
from mapping.config import SemmapConfig
from mapping.filter.laser_odometry import ScanOdometry
from mapping.filter.nodes import NodeBuilder
from mapping.geometry import wrap_angle
from mapping.io.sources import open_events
from mapping.odometry import posed_scans

ROOT = Path(__file__).resolve().parents[2]
FloatArray = NDArray[np.float64]
Feed = list[tuple[int | None, FloatArray, FloatArray]]  # (node id or None for a posed scan, points, odometry)
# The parts profiled; the KD-tree's queries (Cython) count in their callers' own time.
PARTS = ("laser_odometry.py:push", "laser_odometry.py:add_node", "laser_odometry.py:_match",
         "laser_odometry.py:_add_to_cloud", "scan_matching.py:_icp", "scan_matching.py:_linearise",
         "scan_matching.py:_assess", "scan_matching.py:prepare_reference", "scan_matching.py:_normals",
         "laser_odometry.py:_moved", "geometry.py:between")


def feed(log: str, nodes: int) -> Feed:
    """What the node store hands its laser odometry on ``log``'s first ``nodes`` nodes, in order (a node's scan,
    then every later scan but the next node's own, as :meth:`NodeStore.add_posed_scan` skips it)."""
    builder = NodeBuilder(spacing=SemmapConfig().nodes.spacing)
    out: Feed = []
    node_t: dict[int, float] = {}
    for scan, odom in posed_scans(open_events(data_root() / "carmen_slam_benchmark" / LOGS[log])):
        node, posed = builder.push(scan, odom)
        if node is not None:
            if len(node_t) >= nodes:
                break
            node_t[node.id] = node.t
            out.append((node.id, np.asarray(node.points), np.asarray(node.odom, dtype=float)))
        if posed.t != node_t[posed.node]:
            out.append((None, np.asarray(posed.points), np.asarray(posed.odom, dtype=float)))
    return out


def run(items: Feed, config: SemmapConfig) -> tuple[ScanOdometry, list[FloatArray], list[FloatArray], list[int]]:
    """One pass: the odometry, every tracked pose, every node's edge guess, the cloud size at each match."""
    lo = ScanOdometry(config)
    poses: list[FloatArray] = []
    edges: list[FloatArray] = []
    clouds: list[int] = []
    for node, pts, odom in items:
        if node is not None:
            edges.append(lo.add_node(node, pts, odom))
            continue
        cloud = lo.cloud_size  # the cloud this scan is matched against
        pose = lo.push(pts, odom)
        if pose is not None:
            poses.append(pose)
            clouds.append(cloud)
    return lo, poses, edges, clouds


def profile(items: Feed, config: SemmapConfig) -> list[dict[str, object]]:
    """One pass under cProfile: calls, own and cumulative seconds of the parts in ``PARTS``."""
    prof = cProfile.Profile()
    prof.enable()
    run(items, config)
    prof.disable()
    stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    total = next(ct for (file, _, name), (_, _, _, ct, _) in stats.items() if name == "run" and file == __file__)
    rows = []
    for (file, _, name), (_, calls, tt, ct, _) in stats.items():
        key = f"{Path(file).name}:{name}"
        if key in PARTS:
            rows.append({"part": key, "calls": calls, "own_s": round(tt, 3), "cum_s": round(ct, 3),
                         "cum_share": round(ct / total, 3) if total else None})
    return sorted(rows, key=lambda r: -float(r["cum_s"]))  # type: ignore[arg-type]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--logs", default="intel,fr-clinic")
    ap.add_argument("--nodes", type=int, default=200)
    ap.add_argument("--variant", action="append", default=[], metavar="NAME:SECTION.FIELD=VALUE[,...]")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "scan_odometry_cost"))
    args = ap.parse_args()
    variants: dict[str, dict[str, object]] = {"scan_odometry": {}}
    for spec in args.variant:
        name, sep, sets = spec.partition(":")
        if not sep or not name or name in variants:
            raise SystemExit(f"--variant {spec}: expected NAME:SECTION.FIELD=VALUE[,...] with a new NAME")
        variants[name] = config_overrides(sets.split(","))
    results = []
    lines = [f"# The laser odometry alone, first {args.nodes} nodes, best CPU of {args.reps}", "",
             "| log | variant | CPU ms/node | registered / wheel fallbacks | median cloud points | hash "
             "| node edges vs the first variant: cm median / 90 % / max, deg median / 90 % / max |",
             "|---|---|---|---|---|---|---|"]
    for log in args.logs.split(","):
        items = feed(log, args.nodes)
        first: FloatArray | None = None
        for name, sets in variants.items():
            config = SemmapConfig().with_overrides({"nodes.scan_odometry": True, **sets})
            best = np.inf
            for _ in range(args.reps):
                t0 = time.process_time()
                lo, poses, edges, clouds = run(items, config)
                best = min(best, time.process_time() - t0)
            e = np.array(edges)
            digest = hashlib.sha256(np.ascontiguousarray(np.array(poses)).tobytes() + e.tobytes()).hexdigest()[:12]
            row: dict[str, object] = {
                "log": log, "variant": name, "sets": sets, "nodes": len(edges), "cpu_ms_per_node": 1000 * best / len(e),
                "registered": lo.registered, "fallbacks": lo.fallbacks, "cloud_median": float(np.median(clouds)),
                "hash": digest}
            vs = "-"
            if first is None:
                first = e
            else:
                dt = 100 * np.hypot(*(e[:, :2] - first[:, :2]).T)
                dr = np.degrees(np.abs(np.asarray(wrap_angle(e[:, 2] - first[:, 2]))))
                row["edges_vs_first"] = {"cm": [float(np.median(dt)), float(np.percentile(dt, 90)), float(dt.max())],
                                         "deg": [float(np.median(dr)), float(np.percentile(dr, 90)), float(dr.max())]}
                vs = (f"{np.median(dt):.2f} / {np.percentile(dt, 90):.2f} / {dt.max():.1f}; "
                      f"{np.median(dr):.3f} / {np.percentile(dr, 90):.3f} / {dr.max():.2f}")
            if args.profile:
                row["profile"] = profile(items, config)
            results.append(row)
            lines.append(f"| {log} | {name} | {row['cpu_ms_per_node']:.2f} | {lo.registered} / {lo.fallbacks} "
                         f"| {row['cloud_median']:.0f} | `{digest}` | {vs} |")
            print(lines[-1], flush=True)
    if args.profile:
        for row in results:
            lines += ["", f"cProfile, {row['log']}, {row['variant']} (share: cumulative time over the whole "
                      "pass's; the KD-tree queries are in their callers' own time):", "",
                      "| part | calls | own s | cumulative s | share |", "|---|---|---|---|---|"]
            lines += [f"| `{p['part']}` | {p['calls']} | {p['own_s']} | {p['cum_s']} | {p['cum_share']} |"
                      for p in row["profile"]]  # type: ignore[attr-defined]
    out = Path(args.out)
    write_results(out.with_suffix(".json"), {"nodes": args.nodes, "variants": variants, "results": results})
    write_results(out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
