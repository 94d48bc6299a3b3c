"""Are the registered consecutive edges right? Every node-to-node edge of the registered odometry chain of a real
log against the Radish SLAM-corrected poses of the same log (issue 18).

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.consecutive_audit [--logs intel,fr079,aces]
        [--set SECTION.FIELD=VALUE ... --out PATH]

Builds the tour's nodes from the bag exactly as the mapper does (:class:`~mapping.filter.nodes.NodeBuilder` on the
odometry-posed scans, then :class:`~mapping.filter.node_store.NodeStore`, whose consecutive edge every particle
shares: the PCM / odometry-χ² chain and the pose graph's odometry factors). No particle filter runs, so a log takes
a few minutes, not an hour. Truth: the corrected scans put on the raw clock as in
:mod:`benchmarks.mapping.closure_audit`; a node's true pose is the corrected pose of the scan before it and of the
scan after it, each moved by the raw odometry to the node, blended by time (so the raw odometry's heading drift
between the two corrected scans cancels to first order, where the nearest scan alone would keep up to half of it:
Intel's odometry turns about 3° per metre wrong; ``truth_gap_m`` is the odometry travel between the two corrected
scans, the truth's own uncertainty). An edge is **off** when its relative pose is more than ``0.1 m`` or
``2°`` from the true one, **badly off** beyond ``0.3 m`` or ``5°``; the raw odometry's edge is scored the same way.

Writes OUT.json (every edge) and OUT.md (default OUT: benchmarks/results/consecutive_audit).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from benchmarks.cli import overrides_needing_out
from benchmarks.data import data_root
from benchmarks.mapping.closure_audit import CORRECTED, CorrectedPoses, load_truth, relative_error
from benchmarks.mapping.slam_relations import LOGS
from benchmarks.provenance import write_results
from mapping.config import SemmapConfig
from mapping.filter.node_store import NodeStore
from mapping.filter.nodes import Node, NodeBuilder
from mapping.geometry import between, compose, wrap_angle
from mapping.io.sources import open_events
from mapping.odometry import posed_scans

ROOT = Path(__file__).resolve().parents[2]
FloatArray = NDArray[np.float64]
THRESHOLDS = ((0.1, 2.0), (0.3, 5.0))  # (m, deg): off, badly off
SHOWN = 25  # worst edges listed per log in the .md


def chain(path: Path, config: SemmapConfig) -> tuple[list[Node], FloatArray, FloatArray, float]:
    """The nodes of ``path``, their registered edges ``(n, 3)`` (row k: node k in node k-1's frame; row 0 zero),
    the raw odometry edges, and the seconds the registration took."""
    builder = NodeBuilder(spacing=config.nodes.spacing)
    store = NodeStore(config)
    seconds = 0.0
    for scan, odom in posed_scans(open_events(path)):
        node, _ = builder.push(scan, odom)
        if node is not None:
            t0 = time.perf_counter()
            store.add_node(node)
            seconds += time.perf_counter() - t0
    nodes = store.nodes
    reg = np.array([store.odometry_edge(k)[0] for k in range(len(nodes))])
    raw = np.array([np.zeros(3)] + [between(nodes[k - 1].odom, nodes[k].odom) for k in range(1, len(nodes))])
    return nodes, reg, raw, seconds


def true_poses(truth: CorrectedPoses, t: FloatArray, odom: FloatArray) -> tuple[FloatArray, FloatArray]:
    """True poses ``(n, 3)`` of scans at raw times ``t`` with raw odometry ``odom``: the corrected poses of the
    corrected scans before and after, moved by the odometry to the scan and blended linearly in time; and the
    odometry travel (m) between those two corrected scans."""
    order = np.argsort(truth.t, kind="stable")
    ct, cp, co = truth.t[order], truth.pose[order], truth.odom[order]
    j = np.clip(np.searchsorted(ct, t, side="right"), 1, len(ct) - 1)
    i = j - 1
    a = compose(cp[i], between(co[i], odom))
    b = compose(cp[j], between(co[j], odom))
    w = np.clip((t - ct[i]) / np.maximum(ct[j] - ct[i], 1e-9), 0.0, 1.0)
    out = a + w[:, None] * (b - a)
    out[:, 2] = wrap_angle(a[:, 2] + w * wrap_angle(b[:, 2] - a[:, 2]))
    return out, np.hypot(*(co[j, :2] - co[i, :2]).T)


def audit(log_name: str, config: SemmapConfig) -> dict:  # type: ignore[type-arg]
    base = data_root()
    raw_path = base / "carmen_slam_benchmark" / LOGS[log_name]
    truth, truth_info = load_truth(raw_path, base / "radish_corrected_logs" / CORRECTED[log_name])
    nodes, reg, raw, seconds = chain(raw_path, config)
    t = np.array([n.t for n in nodes])
    odom = np.array([n.odom for n in nodes])
    true_pose, gap = true_poses(truth, t, odom)
    edges = []
    for k in range(1, len(nodes)):
        true_rel = between(true_pose[k - 1], true_pose[k])
        rm, rd = relative_error(reg[k], true_rel)
        om, od = relative_error(raw[k], true_rel)
        edges.append({
            "node": k, "t": round(float(t[k]), 3), "registered": bool(np.any(reg[k] != raw[k])),
            "err_m": round(rm, 4), "err_deg": round(rd, 3), "odom_err_m": round(om, 4), "odom_err_deg": round(od, 3),
            "odom_turn_deg": round(float(np.degrees(abs(raw[k][2]))), 2),
            "reg_vs_odom_m": round(float(np.hypot(*(reg[k][:2] - raw[k][:2]))), 4),
            "truth_gap_m": round(float(max(gap[k - 1], gap[k])), 3),
        })  # fmt: skip
    table = {}
    for which, (m_key, d_key) in (("registered", ("err_m", "err_deg")), ("odometry", ("odom_err_m", "odom_err_deg"))):
        for m, deg in THRESHOLDS:
            bad = [e["node"] for e in edges if e[m_key] > m or e[d_key] > deg]
            table[f"{which}>{m}m/{deg}deg"] = bad
    return {
        "log": log_name, "nodes": len(nodes), "truth": truth_info, "register_seconds": round(seconds, 1),
        "fallbacks": sum(not e["registered"] for e in edges),
        "median_err_m": round(float(np.median([e["err_m"] for e in edges])), 4),
        "median_err_deg": round(float(np.median([e["err_deg"] for e in edges])), 3),
        "off": table, "edges": edges,
    }  # fmt: skip


def markdown(results: list[dict], settings: list[str]) -> str:  # type: ignore[type-arg]
    lines = ["# Consecutive registration audit (against the Radish corrected logs)", "",
             f"Settings: {', '.join(settings) or 'defaults'}. Edge k: node k in node k-1's frame; off = more than "
             "the threshold in translation or rotation from the corrected log's relative pose.", "",
             "| log | edges | odometry fallbacks | median error m (deg) | registered > 0.1 m / 2° | > 0.3 m / 5° "
             "| raw odometry > 0.1 m / 2° | > 0.3 m / 5° | registration s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        o = r["off"]
        lines.append(f"| {r['log']} | {r['nodes'] - 1} | {r['fallbacks']} | {r['median_err_m']} ({r['median_err_deg']}) "
                     f"| {len(o['registered>0.1m/2.0deg'])} | {len(o['registered>0.3m/5.0deg'])} "
                     f"| {len(o['odometry>0.1m/2.0deg'])} | {len(o['odometry>0.3m/5.0deg'])} | {r['register_seconds']} |")
    for r in results:
        worst = sorted(r["edges"], key=lambda e: -(e["err_m"] / 0.1 + e["err_deg"] / 2.0))[:SHOWN]
        lines += ["", f"## {r['log']}: registered edges off by > 0.3 m / 5°: "
                  f"{r['off']['registered>0.3m/5.0deg'] or 'none'}", "",
                  f"Worst {len(worst)} edges (by err/0.1 m + err/2°):", "",
                  "| node | t | registered | err m | err deg | raw odometry err m | err deg | odometry turn deg "
                  "| registered − odometry m | truth gap m |", "|---|---|---|---|---|---|---|---|---|---|"]
        lines += [f"| {e['node']} | {e['t']} | {'yes' if e['registered'] else 'fallback'} | {e['err_m']} | "
                  f"{e['err_deg']} | {e['odom_err_m']} | {e['odom_err_deg']} | {e['odom_turn_deg']} | "
                  f"{e['reg_vs_odom_m']} | {e['truth_gap_m']} |" for e in worst]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--logs", default="intel,fr079,aces", help="comma-separated, of " + ", ".join(sorted(CORRECTED)))
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="a config override (repeatable; needs --out)")
    ap.add_argument("--out", default=None, help="OUT.json / OUT.md (default benchmarks/results/consecutive_audit)")
    args = ap.parse_args()
    overrides = overrides_needing_out(args.set, out_given=args.out is not None)
    logs = [s for s in args.logs.split(",") if s]
    for name in logs:
        if name not in CORRECTED:
            raise SystemExit(f"--logs: {name!r} has no corrected log (one of {', '.join(sorted(CORRECTED))})")
    if not (data_root() / "radish_corrected_logs").is_dir():
        sys.exit(f"real data not found at {data_root()}: set SEMMAP_DATA")
    config = SemmapConfig().with_overrides(overrides)
    results = [audit(name, config) for name in logs]
    out = Path(args.out or ROOT / "benchmarks" / "results" / "consecutive_audit")
    write_results(out.with_suffix(".json"), {"settings": args.set, "logs": results}, indent=None)
    text = markdown(results, args.set)
    write_results(out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
