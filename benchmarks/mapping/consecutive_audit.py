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

Logs without a corrected log (fr-clinic, MIT CSAIL) are scored by their relations file instead: an edge's error is
the smallest error of the relations spanning at most ``RELATION_EDGES`` edges across it, the chain dead-reckoned
(every log gets these ``rel_err`` columns too). Each edge also records which verdict made it
(:meth:`~mapping.filter.node_store.NodeStore.edge_source`) and its odometry χ² (the motion model's sigmas, and
``guard_chi2`` with the heading sigma times ``nodes.register_odometry_heading_scale``, the statistic of
``nodes.register_odometry_chi2``); the report gives that χ²'s distribution per verdict for right and badly-off edges.

Writes OUT.json (every edge) and OUT.md (default OUT: benchmarks/results/consecutive_audit).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from benchmarks.cli import overrides_needing_out
from benchmarks.data import data_root, slam_logs
from benchmarks.mapping.closure_audit import CORRECTED, CorrectedPoses, load_truth, relative_error
from benchmarks.mapping.slam_relations import LOGS
from benchmarks.provenance import write_results
from mapping.config import SemmapConfig
from mapping.evaluation.relations import Relations, read_relations
from mapping.filter.node_store import NodeStore, guess_chi2
from mapping.filter.pose_graph import odometry_sigmas
from mapping.filter.reversed_odometry import ReversibleScanOdometry
from mapping.filter.nodes import Node, NodeBuilder
from mapping.geometry import between, compose, wrap_angle
from mapping.io.sources import open_events
from mapping.odometry import posed_scans

ROOT = Path(__file__).resolve().parents[2]
FloatArray = NDArray[np.float64]
THRESHOLDS = ((0.1, 2.0), (0.3, 5.0))  # (m, deg): off, badly off
SHOWN = 25  # worst edges listed per log in the .md
RELATION_EDGES = 3  # relations spanning at most this many edges score the edges they span


@dataclass
class Chain:
    """The registered chain of a log: its nodes, registered and raw odometry edges ``(n, 3)`` (row k: node k in
    node k-1's frame; row 0 zero), each edge's source (:meth:`NodeStore.edge_source`), every scan's time and raw
    odometry, and the seconds the registration took."""

    nodes: list[Node]
    reg: FloatArray
    raw: FloatArray
    sources: list[str]
    scan_t: FloatArray
    scan_odom: FloatArray
    seconds: float
    scan_odometry: dict[str, int] | None = None  # nodes.scan_odometry's registered scans, wheel fallbacks (reversed)
    learned_noise: dict[str, object] | None = None  # the store's learned odometry noise (nodes.register_learned_noise)


def chain(path: Path, config: SemmapConfig, *, max_nodes: int | None = None) -> Chain:
    """Build the nodes of ``path`` (the first ``max_nodes``) and their registered edges as the mapper does."""
    builder = NodeBuilder(spacing=config.nodes.spacing)
    store = NodeStore(config)
    seconds = 0.0
    scan_t, scan_odom = [], []
    for scan, odom in posed_scans(open_events(path)):
        if max_nodes is not None and len(store.nodes) >= max_nodes:
            break
        scan_t.append(scan.t)
        scan_odom.append(np.asarray(odom, dtype=float))
        node, posed = builder.push(scan, odom)
        t0 = time.perf_counter()
        if node is not None:
            store.add_node(node)
        store.add_posed_scan(posed)  # as the mapper does: nodes.scan_odometry's scans between two nodes
        seconds += time.perf_counter() - t0
    nodes = store.nodes
    reg = np.array([store.odometry_edge(k)[0] for k in range(len(nodes))])
    raw = np.array([np.zeros(3)] + [between(nodes[k - 1].odom, nodes[k].odom) for k in range(1, len(nodes))])
    lo = store.scan_odometry
    scale = store.noise.scale()  # the store learns only with nodes.register_learned_noise on
    learned = None if config.nodes.register_learned_noise == "off" else {
        "scale_x_y_theta": None if scale is None else [float(v) for v in scale], "residuals": store.noise.count}
    return Chain(nodes, reg, raw, [store.edge_source(k) for k in range(len(nodes))], np.array(scan_t),
                 np.array(scan_odom), seconds,
                 None if lo is None else {"registered": lo.registered, "fallbacks": lo.fallbacks, **(
                     {"reversed": lo.reversed} if isinstance(lo, ReversibleScanOdometry) else {})}, learned)


def relation_check(c: Chain, edges: FloatArray, relations: Relations) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per edge ``k`` (node k-1 → k), the smallest error (m, deg) of the relations within ``RELATION_EDGES``
    edges that span it, with the chain ``edges`` dead-reckoned and each relation's scans put on their node by the
    raw odometry; NaN where no such relation spans the edge; and ``(seconds apart, m, deg)`` of every relation the
    chain covers. The smallest, because a wrong edge makes every
    relation across it wrong, while a right edge can sit in a relation made wrong by its neighbour."""
    node_t = np.array([n.t for n in c.nodes])
    node_odom = np.array([n.odom for n in c.nodes])
    poses = [np.zeros(3)]
    for k in range(1, len(edges)):
        poses.append(compose(poses[-1], edges[k]))
    at = np.array(poses)

    def pose_at(t: float) -> tuple[int, FloatArray] | None:
        s = int(np.argmin(np.abs(c.scan_t - t)))
        if abs(c.scan_t[s] - t) > 1e-3:
            return None
        i = int(np.searchsorted(node_t, c.scan_t[s], side="right")) - 1
        if i < 0:
            return None
        return i, compose(at[i], between(node_odom[i], c.scan_odom[s]))

    best_m = np.full(len(edges), np.nan)
    best_d = np.full(len(edges), np.nan)
    every: list[tuple[float, float, float]] = []  # (seconds apart, m, deg) of every relation the chain covers
    for t1, t2, delta in zip(relations.t1, relations.t2, relations.delta):
        a, b = pose_at(min(t1, t2)), pose_at(max(t1, t2))
        if a is None or b is None:
            continue
        rel = between(a[1], b[1]) if t1 <= t2 else between(b[1], a[1])
        m, d = relative_error(rel, delta)
        every.append((abs(t2 - t1), m, d))
        if not 0 < b[0] - a[0] <= RELATION_EDGES:
            continue
        for k in range(a[0] + 1, b[0] + 1):
            if not m >= best_m[k]:
                best_m[k], best_d[k] = m, d
    return best_m, best_d, np.array(every).reshape(-1, 3)


def chain_relations(every: FloatArray) -> dict[str, float]:
    """Mean translational (m) and rotational (deg) error of every relation over the dead-reckoned chain, and of
    those under / at least 10 s apart: the chain alone, no filter."""
    short, long = every[:, 0] < 10.0, every[:, 0] >= 10.0
    return {"n": len(every), "mean_m": round(float(every[:, 1].mean()), 4), "mean_deg": round(float(every[:, 2].mean()), 3),
            "short_mean_m": round(float(every[short, 1].mean()), 4) if short.any() else float("nan"),
            "long_mean_m": round(float(every[long, 1].mean()), 4) if long.any() else float("nan")}  # fmt: skip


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


def audit(log_name: str, config: SemmapConfig, *, max_nodes: int | None = None) -> dict:  # type: ignore[type-arg]
    base = data_root()
    raw_path = base / "carmen_slam_benchmark" / LOGS[log_name]
    c = chain(raw_path, config, max_nodes=max_nodes)
    nodes, reg, raw = c.nodes, c.reg, c.raw
    t = np.array([n.t for n in nodes])
    relations = read_relations(base / "carmen_slam_benchmark" / "relations" / f"{log_name}.relations")
    rel_m, rel_d, every = relation_check(c, reg, relations)
    orel_m, orel_d, every_raw = relation_check(c, raw, relations)
    truth_info = None
    if log_name in CORRECTED:
        truth, truth_info = load_truth(raw_path, base / "radish_corrected_logs" / CORRECTED[log_name])
        true_pose, gap = true_poses(truth, t, np.array([n.odom for n in nodes]))
    sigmas = [odometry_sigmas(r, config=config.pose_graph) for r in raw]
    heading = np.array([1.0, 1.0, config.nodes.register_odometry_heading_scale])
    edges = []
    for k in range(1, len(nodes)):
        e = {
            "node": k, "t": round(float(t[k]), 3), "source": c.sources[k], "registered": c.sources[k] != "odometry",
            "odom_turn_deg": round(float(np.degrees(abs(raw[k][2]))), 2),
            "reg_vs_odom_m": round(float(np.hypot(*(reg[k][:2] - raw[k][:2]))), 4),
            "reg_vs_odom_deg": round(float(np.degrees(abs(wrap_angle(reg[k][2] - raw[k][2])))), 3),
            "odom_chi2": round(guess_chi2(reg[k], raw[k], sigmas[k]), 3),
            "guard_chi2": round(guess_chi2(reg[k], raw[k], sigmas[k] * heading), 3),
            "rel_err_m": _rounded(rel_m[k], 4), "rel_err_deg": _rounded(rel_d[k], 3),
            "odom_rel_err_m": _rounded(orel_m[k], 4), "odom_rel_err_deg": _rounded(orel_d[k], 3),
        }  # fmt: skip
        if truth_info is not None:
            true_rel = between(true_pose[k - 1], true_pose[k])
            rm, rd = relative_error(reg[k], true_rel)
            om, od = relative_error(raw[k], true_rel)
            e.update({"err_m": round(rm, 4), "err_deg": round(rd, 3), "odom_err_m": round(om, 4),
                      "odom_err_deg": round(od, 3), "truth_gap_m": round(float(max(gap[k - 1], gap[k])), 3)})
        edges.append(e)
    score = ("err_m", "err_deg", "odom_err_m", "odom_err_deg") if truth_info is not None else (
        "rel_err_m", "rel_err_deg", "odom_rel_err_m", "odom_rel_err_deg")
    table = {}
    for which, (m_key, d_key) in (("registered", score[:2]), ("odometry", score[2:])):
        for m, deg in THRESHOLDS:
            bad = [e["node"] for e in edges if _off(e, m_key, d_key, m, deg)]
            table[f"{which}>{m}m/{deg}deg"] = bad
    scored = [e for e in edges if e[score[0]] is not None]
    return {
        "log": log_name, "nodes": len(nodes), "truth": truth_info, "scored_by": "corrected log" if truth_info
        else f"relations spanning at most {RELATION_EDGES} edges", "scored_edges": len(scored),
        "register_seconds": round(c.seconds, 1), "scan_odometry": c.scan_odometry,
        "learned_noise": c.learned_noise, "fallbacks": sum(not e["registered"] for e in edges),
        "sources": {s: sum(e["source"] == s for e in edges) for s in SOURCES},
        "median_err_m": round(float(np.median([e[score[0]] for e in scored])), 4),
        "median_err_deg": round(float(np.median([e[score[1]] for e in scored])), 3),
        "chain_relations": chain_relations(every), "odometry_relations": chain_relations(every_raw),
        "chi2_by_verdict": chi2_distributions(edges, score),
        "off": table, "edges": edges,
    }  # fmt: skip


SOURCES = ("match", "relaxed", "recovered", "odometry")
QUANTILES = (0.5, 0.9, 0.95, 1.0)


def _relations_cell(c: dict) -> str:  # type: ignore[type-arg]
    return f"{c['mean_m']} ({c['mean_deg']}), {c['short_mean_m']}, {c['long_mean_m']}"


def _rounded(v: float, digits: int) -> float | None:
    return None if not np.isfinite(v) else round(float(v), digits)


def _off(e: dict, m_key: str, d_key: str, m: float, deg: float) -> bool:  # type: ignore[type-arg]
    return e[m_key] is not None and (e[m_key] > m or e[d_key] > deg)


def chi2_distributions(edges: list[dict], keys: tuple[str, str, str, str]) -> dict:  # type: ignore[type-arg]
    """The guard's odometry χ² (``guard_chi2``) of the edges per source, for the right ones (within the first
    threshold), the badly-off ones (beyond the second) and those worse than the raw odometry (by more than the
    first threshold: on fr-clinic the relations hold several edges, so an edge badly off by them can be the
    neighbour's fault, but one worse than the odometry it replaced is its own): count, quantiles ``QUANTILES``
    and the sorted values, so a bound can be read off."""
    (m0, d0), (m1, d1) = THRESHOLDS
    m_key, d_key, om, od = keys
    groups = {"right": lambda e: not _off(e, m_key, d_key, m0, d0),
              "badly_off": lambda e: _off(e, m_key, d_key, m1, d1),
              "worse_than_odometry": lambda e: e[m_key] - e[om] > m0 or e[d_key] - e[od] > d0}  # fmt: skip
    out = {}
    for src in ("match", "relaxed", "recovered"):
        for label, pick in groups.items():
            v = sorted(e["guard_chi2"] for e in edges if e["source"] == src and e[m_key] is not None and pick(e))
            out[f"{src}/{label}"] = {"n": len(v), "quantiles": [round(float(np.quantile(v, q)), 2) for q in QUANTILES]
                                     if v else [], "values": v}
    return out


def markdown(results: list[dict], settings: list[str]) -> str:  # type: ignore[type-arg]
    lines = ["# Consecutive registration audit (against the Radish corrected logs, or the relations file)", "",
             f"Settings: {', '.join(settings) or 'defaults'}. Edge k: node k in node k-1's frame; off = more than "
             "the threshold in translation or rotation from the corrected log's relative pose, or (logs without a "
             f"corrected log) the smallest error of the relations spanning at most {RELATION_EDGES} edges across "
             "it, the chain dead-reckoned. Odometry χ²: the edge against the raw odometry under the motion model's "
             "sigmas (3 dof).", "",
             "| log | scored by | edges (scored) | match / relaxed / recovered / odometry | median error m (deg) "
             "| registered > 0.1 m / 2° | > 0.3 m / 5° | raw odometry > 0.1 m / 2° | > 0.3 m / 5° | registration s "
             "| chain alone: all relations m (deg), < 10 s, ≥ 10 s | raw odometry: the same |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        o, src = r["off"], r["sources"]
        lines.append(f"| {r['log']} | {r['scored_by']} | {r['nodes'] - 1} ({r['scored_edges']}) "
                     f"| {' / '.join(str(src[s]) for s in SOURCES)} | {r['median_err_m']} ({r['median_err_deg']}) "
                     f"| {len(o['registered>0.1m/2.0deg'])} | {len(o['registered>0.3m/5.0deg'])} "
                     f"| {len(o['odometry>0.1m/2.0deg'])} | {len(o['odometry>0.3m/5.0deg'])} | {r['register_seconds']} "
                     f"| {_relations_cell(r['chain_relations'])} | {_relations_cell(r['odometry_relations'])} |")
    lines += ["", "Odometry χ² of the kept edges (heading sigma × register_odometry_heading_scale) by verdict: right "
              "(≤ 0.1 m / 2°), badly off (> 0.3 m / 5°), worse than the raw odometry's edge (by > 0.1 m / 2°); "
              "n: quantiles " + " / ".join(f"{q:g}" for q in QUANTILES), "",
              "| log | " + " | ".join(f"{s} {lab}" for s in ("match", "relaxed", "recovered")
                                    for lab in ("right", "badly off", "worse than odometry")) + " |",
              "|---|" + "---|" * 9]
    for r in results:
        cells = []
        for key, d in r["chi2_by_verdict"].items():
            cells.append(f"{d['n']}: " + " / ".join(f"{v:g}" for v in d["quantiles"]) if d["n"] else "0")
        lines.append(f"| {r['log']} | " + " | ".join(cells) + " |")
    for r in results:
        truth = r["truth"] is not None
        m_key, d_key, om, od = ("err_m", "err_deg", "odom_err_m", "odom_err_deg") if truth else (
            "rel_err_m", "rel_err_deg", "odom_rel_err_m", "odom_rel_err_deg")
        scored = [e for e in r["edges"] if e[m_key] is not None]
        worst = sorted(scored, key=lambda e: -(e[m_key] / 0.1 + e[d_key] / 2.0))[:SHOWN]
        lines += ["", f"## {r['log']}: registered edges off by > 0.3 m / 5°: "
                  f"{r['off']['registered>0.3m/5.0deg'] or 'none'}", "",
                  f"Worst {len(worst)} edges (by err/0.1 m + err/2°):", "",
                  "| node | t | source | err m | err deg | raw odometry err m | err deg | odometry turn deg "
                  "| registered − odometry m | deg | odometry χ² | × heading scale |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        lines += [f"| {e['node']} | {e['t']} | {e['source']} | {e[m_key]} | {e[d_key]} | {e[om]} | {e[od]} "
                  f"| {e['odom_turn_deg']} | {e['reg_vs_odom_m']} | {e['reg_vs_odom_deg']} | {e['odom_chi2']} "
                  f"| {e['guard_chi2']} |" for e in worst]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--logs", default="intel,fr079,aces", help="comma-separated, of " + ", ".join(sorted(LOGS))
                    + " (those without a corrected log are scored by their relations)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="a config override (repeatable; needs --out)")
    ap.add_argument("--nodes", type=int, default=None, help="only the first N nodes of each log (a quick check; "
                    "the relations are scored on that part alone)")
    ap.add_argument("--out", default=None, help="OUT.json / OUT.md (default benchmarks/results/consecutive_audit)")
    args = ap.parse_args()
    overrides = overrides_needing_out(args.set, out_given=args.out is not None)
    logs = slam_logs(args.logs, LOGS)
    config = SemmapConfig().with_overrides(overrides)
    results = [audit(name, config, max_nodes=args.nodes) for name in logs]
    out = Path(args.out or ROOT / "benchmarks" / "results" / "consecutive_audit")
    write_results(out.with_suffix(".json"), {"settings": args.set, "logs": results}, indent=None)
    text = markdown(results, args.set)
    write_results(out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
