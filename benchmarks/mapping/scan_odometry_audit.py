"""Is the laser odometry right, scan by scan? ``nodes.scan_odometry``'s tracked poses alone (no node match, no
filter) against the Radish corrected log of a real log (issue 18).

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.scan_odometry_audit [--logs aces]
        [--set SECTION.FIELD=VALUE ... --out PATH]

Feeds every odometry-posed scan of the log to :class:`~mapping.filter.laser_odometry.ScanOdometry` as the node
store does (a node's scan forced past the motion filter, :class:`~mapping.filter.nodes.NodeBuilder`'s nodes) and
records each registered scan's tracked pose and whether its match was kept or gave way to the wheel increment.
Truth: the corrected scans on the raw clock (:func:`benchmarks.mapping.closure_audit.load_truth`). Between two
consecutive corrected scans (about a metre or a turn apart) the laser odometry's relative pose (the tracked pose
of the last registered scan before each, moved by the wheels to it) and the wheels' are compared with the
corrected one. The report gives the signed and absolute heading error summed over the segments (the signed sum
is the heading the odometry has lost by the end; the absolute sum its local accuracy), by how far the segment
turned, and for straight segments with every scan matched against those where some fell back to the wheels:
where the laser odometry's heading drift enters. ``nodes.scan_odometry`` is set on; ``--set`` adds to it.
With ``nodes.scan_odometry_slip_deg`` set, each heading the slip rule kept (:mod:`mapping.filter.wheel_slip`) is
listed with its match's inlier fraction, conditioning, heading sigma and turn from the wheels, and called right when
its segment's heading error is smaller with it than with its turn taken back: whether anything in the match tells
a wheel slip from the partial match's own heading error.

Writes OUT.json (every segment) and OUT.md (default OUT: benchmarks/results/scan_odometry_audit).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from benchmarks.cli import overrides_needing_out
from benchmarks.data import data_root, slam_logs
from benchmarks.mapping.closure_audit import CORRECTED, load_truth
from benchmarks.mapping.slam_relations import LOGS
from benchmarks.provenance import write_results
from mapping.config import SemmapConfig
from mapping.filter.laser_odometry import ScanOdometry
from mapping.filter.nodes import NodeBuilder
from mapping.geometry import between, compose, wrap_angle
from mapping.io.sources import open_events
from mapping.odometry import posed_scans

FloatArray = NDArray[np.float64]
ROOT = Path(__file__).resolve().parents[2]
TURNS = ((0.0, 3.0), (3.0, 15.0), (15.0, 60.0), (60.0, 360.0))  # degrees a segment truly turned, the report's rows
STRAIGHT_DEG = 3.0  # a segment turning less is straight


def tracked(path: Path, config: SemmapConfig) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_],
                                                      dict[int, dict[str, float]]]:
    """Every registered scan of ``path``: its time, wheel odometry, tracked pose and whether its match was kept; and
    for each scan (by index) that kept a partial match's heading (``nodes.scan_odometry_slip_deg``) that match's
    inlier fraction, conditioning, heading sigma from its information (deg), turn from the wheels (deg) and the
    wheels' step (m, deg)."""
    builder = NodeBuilder(spacing=config.nodes.spacing)
    lo = ScanOdometry(config)
    t, odom, pose, kept = [], [], [], []
    slips: dict[int, dict[str, float]] = {}

    def push(scan_t: float, points: FloatArray, scan_odom: FloatArray, force: bool) -> None:
        before, slipped = lo.registered, lo.slips
        p = lo.push(points, scan_odom, force=force)
        if p is not None:
            t.append(scan_t)
            odom.append(np.asarray(scan_odom, dtype=float))
            pose.append(p)
            kept.append(lo.registered > before or not t[:-1])
            if lo.slips > slipped and lo.last_match is not None:
                step = between(odom[-2], odom[-1])
                cov = np.linalg.pinv(lo.last_match.information)
                slips[len(t) - 1] = {
                    "fitness": round(float(lo.last_match.fitness), 4),
                    "conditioning": round(float(lo.last_match.conditioning), 4),
                    "sigma_deg": round(float(np.degrees(np.sqrt(max(float(cov[2, 2]), 0.0)))), 4),
                    "turn_deg": round(float(np.degrees(wrap_angle(p[2] - pose[-2][2] - step[2]))), 3),
                    "step_m": round(float(np.hypot(step[0], step[1])), 4),
                    "step_deg": round(float(np.degrees(wrap_angle(step[2]))), 3)}  # fmt: skip

    for scan, scan_odom in posed_scans(open_events(path)):
        node, posed = builder.push(scan, scan_odom)
        if node is not None:
            push(node.t, node.points, node.odom, True)
        if node is None or posed.t != node.t:
            push(posed.t, posed.points, posed.odom, False)
    return np.array(t), np.array(odom), np.array(pose), np.array(kept), slips


def segments(log_name: str, config: SemmapConfig) -> tuple[list[dict[str, float]], list[dict[str, float]]]:
    """Per pair of consecutive corrected scans: the true turn (deg) and distance (m), the laser odometry's and the
    wheels' signed heading error (deg) and position error (m), and the scans kept / given way to the wheels. And
    every slip-kept heading (:func:`tracked`) with its segment's true turn and heading error, and that error
    without the segment's slips (their turns taken back): the slip is **right** when it made the error smaller."""
    base = data_root()
    raw_path = base / "carmen_slam_benchmark" / LOGS[log_name]
    truth, _ = load_truth(raw_path, base / "radish_corrected_logs" / CORRECTED[log_name])
    t, odom, pose, kept, slips = tracked(raw_path, config)
    order = np.argsort(truth.t, kind="stable")
    ct, cp, co = truth.t[order], truth.pose[order], truth.odom[order]
    last = np.searchsorted(t, ct, side="right") - 1  # the last registered scan at or before each corrected scan
    out, slip_rows = [], []
    for k in range(1, len(ct)):
        i, j = int(last[k - 1]), int(last[k])
        if i < 0:
            continue
        a = compose(pose[i], between(odom[i], co[k - 1]))
        b = compose(pose[j], between(odom[j], co[k]))
        true, laser, wheels = between(cp[k - 1], cp[k]), between(a, b), between(co[k - 1], co[k])
        out.append({
            "t": round(float(ct[k]), 3), "turn_deg": round(float(np.degrees(true[2])), 3),
            "dist_m": round(float(np.hypot(true[0], true[1])), 3),
            "laser_deg": round(float(np.degrees(wrap_angle(laser[2] - true[2]))), 3),
            "wheels_deg": round(float(np.degrees(wrap_angle(wheels[2] - true[2]))), 3),
            "laser_m": round(float(np.hypot(*(laser[:2] - true[:2]))), 4),
            "wheels_m": round(float(np.hypot(*(wheels[:2] - true[:2]))), 4),
            "kept": int(kept[i + 1:j + 1].sum()), "wheels": int((~kept[i + 1:j + 1]).sum()),
        })  # fmt: skip
        here = [n for n in range(i + 1, j + 1) if n in slips]
        without = out[-1]["laser_deg"] - sum(slips[n]["turn_deg"] for n in here)
        for n in here:
            slip_rows.append({**slips[n], "t": round(float(t[n]), 3), "segment_turn_deg": out[-1]["turn_deg"],
                              "segment_err_deg": out[-1]["laser_deg"], "without_deg": round(without, 3),
                              "right": abs(out[-1]["laser_deg"]) < abs(without)})  # fmt: skip
    return out, slip_rows


SLIP_KEYS = ("fitness", "conditioning", "sigma_deg", "turn_deg", "step_m", "step_deg", "segment_turn_deg")


def slip_summary(rows: list[dict[str, float]]) -> dict[str, object]:
    """Right and wrong slip-kept headings: how many, the heading they took off the segments' |error| (deg), and
    the 10th / 50th / 90th percentiles of each feature's magnitude: whether any of them tells the two apart."""
    out: dict[str, object] = {}
    for label, right in (("right", True), ("wrong", False)):
        g = [r for r in rows if r["right"] == right]
        out[label] = {"n": len(g), "gain_deg": round(sum(abs(r["without_deg"]) - abs(r["segment_err_deg"]) for r in g), 1),
                      **{k: [round(float(q), 3) for q in np.percentile([abs(r[k]) for r in g], (10, 50, 90))]
                         if g else [] for k in SLIP_KEYS}}  # fmt: skip
    return out


def summary(seg: list[dict[str, float]]) -> dict[str, object]:
    """The sums of the report: overall, by true turn, and straight segments all matched or not."""
    def sums(rows: list[dict[str, float]]) -> dict[str, float]:
        return {"n": len(rows), **{f"{w}_{s}": round(float(f([r[f"{w}_deg"] for r in rows])), 2) if rows else 0.0
                for w in ("laser", "wheels") for s, f in (("signed", np.sum), ("abs", lambda v: np.abs(v).sum()))},
                "laser_m": round(float(sum(r["laser_m"] for r in rows)), 2),
                "wheels_m": round(float(sum(r["wheels_m"] for r in rows)), 2),
                "kept": sum(r["kept"] for r in rows), "to_wheels": sum(r["wheels"] for r in rows)}  # fmt: skip

    straight = [r for r in seg if abs(r["turn_deg"]) < STRAIGHT_DEG]
    return {"all": sums(seg),
            "by_turn": {f"{lo:g}-{hi:g}": sums([r for r in seg if lo <= abs(r["turn_deg"]) < hi]) for lo, hi in TURNS},
            "straight_all_matched": sums([r for r in straight if r["wheels"] == 0]),
            "straight_some_to_wheels": sums([r for r in straight if r["wheels"] > 0])}  # fmt: skip


def markdown(results: list[dict], settings: list[str]) -> str:  # type: ignore[type-arg]
    lines = ["# Laser odometry against the corrected log, segment by segment", "",
             f"Settings: nodes.scan_odometry=true {' '.join(settings)}. A segment joins two consecutive corrected "
             "scans. Heading error of the laser odometry's relative pose (and the wheels') against the corrected "
             "one, summed: signed (the heading lost by the end) and absolute (local accuracy), deg; position "
             "error summed, m; registered scans whose match was kept / gave way to the wheel increment.", "",
             "| log | rows | segments | laser signed | laser abs | wheels signed | wheels abs | laser m | wheels m "
             "| kept / to wheels |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        s = r["summary"]
        rows = [("all", s["all"])] + [(f"turn {k}°", v) for k, v in s["by_turn"].items()] + [
            ("straight, every scan matched", s["straight_all_matched"]),
            ("straight, some to the wheels", s["straight_some_to_wheels"])]
        for label, v in rows:
            lines.append(f"| {r['log']} | {label} | {v['n']} | {v['laser_signed']} | {v['laser_abs']} "
                         f"| {v['wheels_signed']} | {v['wheels_abs']} | {v['laser_m']} | {v['wheels_m']} "
                         f"| {v['kept']} / {v['to_wheels']} |")
    if any(r["slips"]["right"]["n"] + r["slips"]["wrong"]["n"] for r in results):
        lines += ["", "Slip-kept headings (nodes.scan_odometry_slip_deg): right when the segment's |heading error| is "
                  "smaller with them than with their turns taken back; |gain| taken off the segments' errors, deg; "
                  "each feature's |value| at the 10th / 50th / 90th percentile.", "",
                  "| log | verdict | n | gain deg | " + " | ".join(SLIP_KEYS) + " |",
                  "|---|---|---|---|" + "---|" * len(SLIP_KEYS)]
        for r in results:
            for label in ("right", "wrong"):
                v = r["slips"][label]
                lines.append(f"| {r['log']} | {label} | {v['n']} | {v['gain_deg']} | "
                             + " | ".join(" / ".join(f"{q:g}" for q in v[k]) for k in SLIP_KEYS) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--logs", default="aces", help="comma-separated, of " + ", ".join(sorted(CORRECTED)))
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="a config override on top of nodes.scan_odometry=true (repeatable; needs --out)")
    ap.add_argument("--out", default=None, help="OUT.json / OUT.md (default benchmarks/results/scan_odometry_audit)")
    args = ap.parse_args()
    overrides = overrides_needing_out(args.set, out_given=args.out is not None)
    logs = slam_logs(args.logs, CORRECTED, unknown="has no corrected log")
    config = SemmapConfig().with_overrides({"nodes.scan_odometry": True, **overrides})
    results = []
    for name in logs:
        seg, slip_rows = segments(name, config)
        results.append({"log": name, "summary": summary(seg), "slips": slip_summary(slip_rows), "segments": seg,
                        "slip_rows": slip_rows})
    out = Path(args.out or ROOT / "benchmarks" / "results" / "scan_odometry_audit")
    write_results(out.with_suffix(".json"), {"settings": args.set, "logs": results}, indent=None)
    text = markdown(results, args.set)
    write_results(out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
