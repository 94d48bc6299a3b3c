"""Where a real-log map's remaining relations error lies: by the relations' time gap and by place, against the
chain alone and a final batch re-solve (issue 18).

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.remaining_split --log mit-csail --seed 0 \
        --set nodes.scan_odometry=true --out benchmarks/results/NAME

Maps the log once (``slam_relations``'s run: 10 particles, the same config) and scores per-scan trajectories
that share the export's scan-to-node registrations (:func:`mapping.map_export.trajectory`) but differ in the
node poses:

* ``ml``: the ML particle's estimate (the figure ``slam_relations`` reports);
* ``chain``: the node chain dead-reckoned from the store's consecutive edges (no closure);
* ``batch``: the ML particle's own factors re-solved by Levenberg-Marquardt from its estimate (what iSAM2's
  incremental solution leaves on the table);
* ``batch_gauss``: the same without the closures' Huber kernel.

Each is split by the relations' time gap (bins in seconds) with, per bin, its count, its mean translational and
rotational error and its share of the overall mean (Σ error of the bin / all relations); and ``ml`` by place
(a square grid on the ML trajectory at the relation's first stamp, the cells holding the most error) and by
the relation's first stamp (time windows). Writes OUT.json and OUT.md.
"""

from __future__ import annotations

import argparse
import math
import pickle
import sys
from pathlib import Path

import gtsam
import numpy as np

from benchmarks.cli import overrides_needing_out
from benchmarks.mapping.slam_relations import LOGS, PUBLISHED, data_dir
from benchmarks.provenance import write_results
from mapping.config import ParticleConfig, SemmapConfig
from mapping.evaluation.relations import Relations, read_relations, relation_errors
from mapping.filter.pose_graph import FactorRecord, gtsam_factor
from mapping.geometry import compose, wrap_angle
from mapping.io.tum import Trajectory
from mapping.pipeline import map_path
from mapping.semantic_graph import SemanticGraphMapper

GAP_BINS = (0.0, 1.0, 3.0, 10.0, 30.0, 100.0, math.inf)
FloatArray = np.ndarray


def scan_trajectory(mapper: SemanticGraphMapper, node_poses: FloatArray) -> Trajectory:
    """Every scan at ``node_poses[its node] ⊕ its registration to the node`` (the export's rule)."""
    store = mapper.evidence.store
    rel = store.scan_relatives()
    node = np.asarray(store.scan_node, dtype=int)
    t = np.asarray(store.scan_t, dtype=float)
    poses = compose(np.asarray(node_poses)[node], rel)
    order = np.argsort(t, kind="stable")
    return Trajectory(t=t[order], poses=poses[order])


def chain_poses(mapper: SemanticGraphMapper) -> FloatArray:
    """The node chain dead-reckoned from the store's consecutive edges, node 0 at the ML estimate of node 0."""
    store = mapper.evidence.store
    out = np.zeros((len(store.nodes), 3))
    out[0] = mapper.ml_particle().est[0]
    for k in range(1, len(store.nodes)):
        out[k] = compose(out[k - 1], store.odometry_edge(k)[0])
    return out


def batch_poses(factors: list[FactorRecord], initial: FloatArray, *, huber: bool) -> FloatArray:
    """``factors`` solved by Levenberg-Marquardt from ``initial`` (``huber=False``: every kernel dropped)."""
    graph = gtsam.NonlinearFactorGraph()
    for rec in factors:
        graph.add(gtsam_factor(rec if huber else FactorRecord(rec.kind, rec.keys, rec.measurement,
                                                              rec.information, None)))
    values = gtsam.Values()
    for k, p in enumerate(initial):
        values.insert(k, gtsam.Pose2(*p))
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(100)
    res = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
    return np.asarray(gtsam.utilities.extractPose2(res), dtype=float).reshape(-1, 3)


def errors(traj: Trajectory, rel: Relations) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per relation translational (m), rotational (deg) error and the used mask."""
    err, used, _ = relation_errors(traj, rel)
    trans = np.hypot(err[:, 0], err[:, 1])
    rot = np.degrees(np.abs(np.asarray(wrap_angle(np.nan_to_num(err[:, 2]))).reshape(-1)))
    return trans, rot, used


def by_gap(trans: FloatArray, rot: FloatArray, used: FloatArray, rel: Relations) -> list[dict[str, float]]:
    dt = np.abs(rel.t2 - rel.t1)
    total = max(int(used.sum()), 1)
    rows = []
    for lo, hi in zip(GAP_BINS[:-1], GAP_BINS[1:]):
        m = used & (dt >= lo) & (dt < hi)
        n = int(m.sum())
        rows.append({
            "gap_s": f"{lo:g}-{hi:g}", "n": n,
            "trans_mean_m": round(float(trans[m].mean()), 4) if n else None,
            "rot_mean_deg": round(float(rot[m].mean()), 3) if n else None,
            "share_m": round(float(trans[m].sum() / total), 4),
        })  # fmt: skip
    return rows


def by_place(trans: FloatArray, used: FloatArray, rel: Relations, traj: Trajectory, cell: float,
             top: int) -> list[dict[str, float]]:  # fmt: skip
    """The grid cells (``cell`` m) of the relation's first pose on ``traj`` holding the most error."""
    idx = np.clip(np.searchsorted(traj.t, rel.t1), 0, len(traj.t) - 1)
    xy = traj.poses[idx, :2]
    keys = np.floor(xy / cell).astype(int)
    total = max(int(used.sum()), 1)
    cells: dict[tuple[int, int], list[int]] = {}
    for i in np.flatnonzero(used):
        cells.setdefault((int(keys[i, 0]), int(keys[i, 1])), []).append(int(i))
    rows = []
    for (cx, cy), members in cells.items():
        m = np.array(members)
        short = m[np.abs(rel.t2[m] - rel.t1[m]) < 10.0]
        rows.append({
            "cell_xy_m": [cx * cell, cy * cell], "n": len(m), "trans_mean_m": round(float(trans[m].mean()), 4),
            "share_m": round(float(trans[m].sum() / total), 4),
            "short_share_m": round(float(trans[short].sum() / total), 4),
            "t1_s": [round(float(rel.t1[m].min()), 1), round(float(rel.t1[m].max()), 1)],
        })  # fmt: skip
    rows.sort(key=lambda r: -r["share_m"])
    return rows[:top]


def by_time(trans: FloatArray, used: FloatArray, rel: Relations, window: float) -> list[dict[str, float]]:
    t0 = float(rel.t1.min())
    w = np.floor((rel.t1 - t0) / window).astype(int)
    total = max(int(used.sum()), 1)
    rows = []
    for k in np.unique(w):
        m = used & (w == k)
        short = m & (np.abs(rel.t2 - rel.t1) < 10.0)
        if m.any():
            rows.append({
                "t1_from_s": round(k * window, 1), "n": int(m.sum()),
                "trans_mean_m": round(float(trans[m].mean()), 4), "share_m": round(float(trans[m].sum() / total), 4),
                "short_share_m": round(float(trans[short].sum() / total), 4),
            })  # fmt: skip
    return rows


def dump(mapper: SemanticGraphMapper, path: Path) -> None:
    """The node scans, every posed scan (before its registration to its node) and the ML particle's graph."""
    store = mapper.evidence.store
    ml = mapper.ml_particle()
    payload = {
        "node_points": [n.points for n in store.nodes], "node_odom": [n.odom for n in store.nodes],
        "node_t": [n.t for n in store.nodes], "edges": [store.odometry_edge(k) for k in range(len(store.nodes))],
        "scan_t": list(store.scan_t), "scan_node": list(store.scan_node), "scan_guess": [r.copy() for r in store.scan_rel],
        "scan_points": list(store._scan_points), "ml_est": np.asarray(ml.est), "factors": list(ml.poses.factors),
    }  # fmt: skip
    with path.open("wb") as f:
        pickle.dump(payload, f)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--log", required=True, choices=sorted(LOGS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--cell", type=float, default=5.0, help="metres, the place grid")
    ap.add_argument("--window", type=float, default=50.0, help="seconds, the time windows")
    ap.add_argument("--top", type=int, default=12, help="place cells listed")
    ap.add_argument("--out", required=True)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE")
    ap.add_argument("--dump", default=None, help="also pickle the store's scans and the ML graph here (offline study)")
    args = ap.parse_args()
    overrides = overrides_needing_out(args.set, out_given=True)
    base = data_dir() / "carmen_slam_benchmark"
    rel = read_relations(base / "relations" / f"{args.log}.relations")
    cfg = SemmapConfig(particles=ParticleConfig(count=args.particles, seed=args.seed)).with_overrides(overrides)
    mapper, _ = map_path(base / LOGS[args.log], config=cfg)
    ml = mapper.ml_particle()
    if args.dump:
        dump(mapper, Path(args.dump))
    variants = {
        "ml": np.asarray(ml.est, dtype=float),
        "chain": chain_poses(mapper),
        "batch": batch_poses(ml.poses.factors, ml.est, huber=True),
        "batch_gauss": batch_poses(ml.poses.factors, ml.est, huber=False),
    }
    store = mapper.evidence.store
    store.scan_relatives()
    sources = [store.edge_source(k) for k in range(len(store.nodes))]
    result: dict[str, object] = {
        "log": args.log, "seed": args.seed, "settings": args.set, "nodes": len(store.nodes),
        "scans_registered": round(float(np.mean(store.scan_registered)), 4),
        "edge_sources": {s: sources.count(s) for s in sorted(set(sources))},
        "closures_ml": sum(1 for r in ml.poses.factors if r.kind == "constraint"),
        "published_gmapping_m": PUBLISHED[args.log][1], "variants": {},
    }  # fmt: skip
    for name, poses in variants.items():
        traj = scan_trajectory(mapper, poses)
        trans, rot, used = errors(traj, rel)
        entry: dict[str, object] = {
            "trans_mean_m": round(float(trans[used].mean()), 4), "rot_mean_deg": round(float(rot[used].mean()), 3),
            "used": int(used.sum()), "by_gap": by_gap(trans, rot, used, rel),
        }  # fmt: skip
        if name == "ml":
            entry["by_place"] = by_place(trans, used, rel, traj, args.cell, args.top)
            entry["by_time"] = by_time(trans, used, rel, args.window)
            worst = np.argsort(-np.where(used, trans, -1.0))[:15]
            entry["worst"] = [{"t1": round(float(rel.t1[i]), 2), "t2": round(float(rel.t2[i]), 2),
                               "trans_m": round(float(trans[i]), 3), "rot_deg": round(float(rot[i]), 2)}
                              for i in worst]  # fmt: skip
        result["variants"][name] = entry  # type: ignore[index]
        print(name, entry["trans_mean_m"], entry["rot_mean_deg"], flush=True)
    out = Path(args.out)
    write_results(out.with_suffix(".json"), result)
    write_results(out.with_suffix(".md"), markdown(result))


def markdown(r: dict) -> str:  # type: ignore[type-arg]
    v = r["variants"]
    lines = [f"# Remaining relations error, {r['log']} seed {r['seed']} ({' '.join(r['settings']) or 'defaults'})", "",
             f"{r['nodes']} nodes, scans registered to their node {r['scans_registered']:.1%}, edges "
             f"{r['edge_sources']}, ML closures {r['closures_ml']}; GMapping {r['published_gmapping_m']} m.", "",
             "| gap s | n | " + " | ".join(f"{k}: m (deg), share m" for k in v) + " |",
             "|---|---|" + "---|" * len(v)]  # fmt: skip
    for i, row in enumerate(v["ml"]["by_gap"]):
        cells = []
        for k in v:
            b = v[k]["by_gap"][i]
            cells.append("–" if not b["n"] else f"{b['trans_mean_m']:.3f} ({b['rot_mean_deg']:.2f}), {b['share_m']:.4f}")
        lines.append(f"| {row['gap_s']} | {row['n']} | " + " | ".join(cells) + " |")
    lines.append("| all | " + str(v["ml"]["used"]) + " | "
                 + " | ".join(f"{v[k]['trans_mean_m']:.4f} ({v[k]['rot_mean_deg']:.2f})" for k in v) + " |")
    lines += ["", "By place (ML, the cells holding most error):", "", "| cell x, y m | n | mean m | share m | "
              "of it < 10 s | t1 s |", "|---|---|---|---|---|---|"]  # fmt: skip
    for c in v["ml"]["by_place"]:
        lines.append(f"| {c['cell_xy_m'][0]:g}, {c['cell_xy_m'][1]:g} | {c['n']} | {c['trans_mean_m']:.3f} | "
                     f"{c['share_m']:.4f} | {c['short_share_m']:.4f} | {c['t1_s'][0]}-{c['t1_s'][1]} |")
    lines += ["", "By time (ML):", "", "| t1 from s | n | mean m | share m | of it < 10 s |", "|---|---|---|---|---|"]
    for c in v["ml"]["by_time"]:
        lines.append(f"| {c['t1_from_s']} | {c['n']} | {c['trans_mean_m']:.3f} | {c['share_m']:.4f} | "
                     f"{c['short_share_m']:.4f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
