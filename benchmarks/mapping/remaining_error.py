"""Where does a real-log map's remaining error come from: wrong accepted closures, missed loops, or the chain?
(issue 18)

    python -m benchmarks.mapping.remaining_error AUDIT.json [AUDIT.json ...] [--out benchmarks/results/NAME]

Reads closure audits (:mod:`benchmarks.mapping.closure_audit`: every candidate with its truth, and each node's
true pose, the ML particle's estimate and the registered odometry chain) and scores, with the Kümmerle relations of
the log on the nodes alone (node poses interpolated to the relation stamps, gaps up to ``--gap`` seconds; the truth's
own figure is the floor of that approximation):

* ``truth``, ``ml``, ``chain``: the nodes' true poses, the ML particle's estimate, the chain dead-reckoned;
* re-solved pose graphs (gtsam, Levenberg-Marquardt) of the registered chain (the motion model's sigmas) plus
  * ``ml_closures``: the closures the ML particle held (the solve's own figure for the ML map: how well this
    approximation reproduces it),
  * ``ml_right``: those of them within 1 m / 10° of the truth (the wrong ones taken out),
  * ``all_right``: every converged closure within 0.3 m / 3° of the truth, held or not (the best the proposals
    offered),
  * ``oracle``: one true closure per revisit pair the audit's truth offers (nodes ≥ 30 s apart, truly within 1 m
    and 20°), at the true relative pose (what the chain allows when every loop is closed right).

and the registered chain's own error: consecutive edges off the truth by more than 0.3 m / 5°, and its heading
error against the truth over the true revisit pairs; and PCM replayed (:class:`ClosureVerifier`, χ² ``--pcm-chi2``,
the chain at the motion model's sigmas × each ``--pcm-scales`` value, closures at the constraint floor) on the
ML particle's closures and on every converged one: which right and wrong closures it refutes. Writes OUT.json and
OUT.md.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gtsam
import numpy as np
from numpy.typing import NDArray

from benchmarks.data import data_root
from benchmarks.provenance import write_results
from mapping.evaluation.relations import read_relations, relations_error
from mapping.filter.closure_verification import Closure, ClosureVerifier, OdometryChain
from mapping.filter.pose_graph import odometry_sigmas
from mapping.geometry import between, wrap_angle
from mapping.io.tum import Trajectory

ROOT = Path(__file__).resolve().parents[2]
FloatArray = NDArray[np.float64]
CLOSURE_SIGMAS = np.array([0.1, 0.1, np.radians(2.0)])  # region_match.sigma_xy / sigma_theta, the constraint floor
REVISIT_S, REVISIT_M, REVISIT_DEG = 30.0, 1.0, 20.0


def node_relations(t: FloatArray, poses: FloatArray, log: str, gap: float) -> tuple[float, float]:
    rel = relations_error(Trajectory(t=t, poses=poses),
                          read_relations(data_root() / "carmen_slam_benchmark" / "relations" / f"{log}.relations"),
                          interpolation_gap=gap)  # fmt: skip
    return round(rel.translation_m.mean, 4), round(rel.rotation_deg.mean, 3)


def solve(chain: FloatArray, closures: list[tuple[int, int, FloatArray]]) -> FloatArray:
    """The chain's edges (motion-model sigmas) plus ``closures`` (a, b, pose of b in a's frame), from the chain."""
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    graph.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(*chain[0]), gtsam.noiseModel.Diagonal.Sigmas([1e-4] * 3)))
    for k, p in enumerate(chain):
        values.insert(k, gtsam.Pose2(*p))
        if k:
            rel = between(chain[k - 1], p)
            graph.add(gtsam.BetweenFactorPose2(k - 1, k, gtsam.Pose2(*rel),
                                               gtsam.noiseModel.Diagonal.Sigmas(odometry_sigmas(rel))))  # fmt: skip
    noise = gtsam.noiseModel.Diagonal.Sigmas(CLOSURE_SIGMAS)
    for a, b, pose in closures:
        graph.add(gtsam.BetweenFactorPose2(a, b, gtsam.Pose2(*pose), noise))
    out = gtsam.LevenbergMarquardtOptimizer(graph, values).optimize()
    return np.array([[out.atPose2(k).x(), out.atPose2(k).y(), out.atPose2(k).theta()] for k in range(len(chain))])


def revisit_pairs(t: FloatArray, gt: FloatArray) -> list[tuple[int, int]]:
    """One pair per revisited node: its nearest older node ≥ REVISIT_S earlier, truly within REVISIT_M, REVISIT_DEG."""
    out = []
    for b in range(len(t)):
        old = np.flatnonzero(t <= t[b] - REVISIT_S)
        if not len(old):
            continue
        d = np.hypot(*(gt[old, :2] - gt[b, :2]).T)
        turn = np.degrees(np.abs(wrap_angle(gt[old, 2] - gt[b, 2])))
        ok = (d <= REVISIT_M) & (turn <= REVISIT_DEG)
        if ok.any():
            out.append((int(old[ok][np.argmin(d[ok])]), b))
    return out


def pcm_replay(chain: FloatArray, cands: list[dict], *, chi2: float, scale: float) -> dict[str, int]:  # type: ignore[type-arg]
    """PCM over ``cands`` on the chain at the motion model's sigmas × ``scale``: the right (0.3 m / 3°) and wrong
    (beyond 1 m / 10°) ones it refutes, of how many."""
    odo = OdometryChain(sigma_scale=scale)
    for k in range(1, len(chain)):
        odo.append(between(chain[k - 1], chain[k]))
    floor = np.diag(CLOSURE_SIGMAS**2)
    refuted = set(ClosureVerifier(chi2, odo).refuted(
        [Closure(c["ref_node"], c["cur_node"], np.array(c["pose"]), floor) for c in cands]))  # fmt: skip
    right = [i for i, c in enumerate(cands) if c["truth"]["error_m"] <= 0.3 and c["truth"]["error_deg"] <= 3.0]
    wrong = [i for i, c in enumerate(cands) if c["truth"]["error_m"] > 1.0 or c["truth"]["error_deg"] > 10.0]
    return {"right": len(right), "right_refuted": len(refuted & set(right)), "wrong": len(wrong),
            "wrong_refuted": len(refuted & set(wrong))}  # fmt: skip


def analyse(path: Path, gap: float, *, pcm_chi2: float = 16.3, pcm_scales: tuple[float, ...] = (3.0, 1.0)) -> dict:  # type: ignore[type-arg]
    d = json.loads(path.read_text())
    t = np.array(d["node_t"])
    gt, ml, chain = (np.array(d[k]) for k in ("node_truth", "node_ml", "node_chain"))
    edges = [c for c in d["candidates"] if c["proposal"] == "edge"]

    def err(c: dict) -> tuple[float, float]:  # type: ignore[type-arg]
        return c["truth"]["error_m"], c["truth"]["error_deg"]

    def within(c: dict, m: float, deg: float) -> bool:  # type: ignore[type-arg]
        e_m, e_deg = err(c)
        return e_m <= m and e_deg <= deg

    held = [c for c in edges if c["held_by_ml"]]
    wrong_held = [c for c in held if not within(c, 1.0, 10.0)]
    near_held = [c for c in held if within(c, 1.0, 10.0) and not within(c, 0.3, 3.0)]
    right_conv = [c for c in edges if c["converged"] and within(c, 0.3, 3.0)]

    def closures(cs: list[dict]) -> list[tuple[int, int, FloatArray]]:  # type: ignore[type-arg]
        return [(c["ref_node"], c["cur_node"], np.array(c["pose"])) for c in cs]

    pairs = revisit_pairs(t, gt)
    oracle = [(a, b, between(gt[a], gt[b])) for a, b in pairs]
    log = d["log"]
    scores = {"truth": node_relations(t, gt, log, gap), "ml": node_relations(t, ml, log, gap),
              "chain": node_relations(t, chain, log, gap)}  # fmt: skip
    for name, cs in (("ml_closures", closures(held)), ("ml_right", closures([c for c in held if c not in wrong_held])),
                     ("all_right", closures(right_conv)), ("oracle", oracle)):  # fmt: skip
        scores[name] = node_relations(t, solve(chain, cs), log, gap)
    # the chain's own error
    step_chain = between(chain[:-1], chain[1:])
    step_true = between(gt[:-1], gt[1:])
    e = between(step_true, step_chain)
    bad = (np.hypot(e[:, 0], e[:, 1]) > 0.3) | (np.degrees(np.abs(wrap_angle(e[:, 2]))) > 5.0)
    loop_heading = [float(np.degrees(abs(wrap_angle(between(chain[a], chain[b])[2] - between(gt[a], gt[b])[2]))))
                    for a, b in pairs]  # fmt: skip
    wrong_rows = [{"ref": c["ref_node"], "cur": c["cur_node"], "source": c["source"], "error_m": err(c)[0],
                   "error_deg": err(c)[1], "path_m": c["scores"]["path_m"],
                   "heading_off_chain_deg": c["scores"]["odometry_disagreement_deg"],
                   "odometry_chi2": c["scores"]["odometry_chi2"], "fitness": round(c["fitness"], 3),
                   "held_by": c["held_by"]} for c in wrong_held]  # fmt: skip
    right_deg = [c["scores"]["odometry_disagreement_deg"] for c in right_conv]
    wrong_conv = [c for c in edges if c["converged"] and not within(c, 1.0, 10.0)]
    wrong_deg = [c["scores"]["odometry_disagreement_deg"] for c in wrong_conv]
    converged = [c for c in edges if c["converged"]]
    pcm = {f"{scale:g}": {"ml": pcm_replay(chain, held, chi2=pcm_chi2, scale=scale),
                          "converged": pcm_replay(chain, converged, chi2=pcm_chi2, scale=scale)}
           for scale in pcm_scales}  # fmt: skip
    return {
        "audit": path.stem, "pcm": pcm, "log": log, "seed": d["seed"], "settings": d["settings"], "relations_m": d["relations_m"],
        "relations_deg": d["relations_deg"], "nodes": len(t), "scores": scores,
        "held": len(held), "held_near": len(near_held), "held_wrong": len(wrong_held), "wrong_held": wrong_rows,
        "right_converged": len(right_conv), "right_converged_held": sum(c["held_by_ml"] for c in right_conv),
        "wrong_converged": len(wrong_conv), "recall": d["recall"],
        "right_heading_off_chain_deg": [round(float(q), 2) for q in np.quantile(right_deg, [0.5, 0.9, 1.0])] if right_deg else None,
        "wrong_heading_off_chain_deg": [round(float(q), 2) for q in np.quantile(wrong_deg, [0.0, 0.1, 0.5])] if wrong_deg else None,
        "chain_bad_edges": int(bad.sum()), "chain_bad_edge_nodes": (np.flatnonzero(bad) + 1).tolist(),
        "revisit_pairs": len(pairs),
        "chain_loop_heading_deg": [round(float(q), 2) for q in np.quantile(loop_heading, [0.5, 0.9, 1.0])] if pairs else None,
    }  # fmt: skip


def markdown(rows: list[dict], gap: float) -> str:  # type: ignore[type-arg]
    lines = ["# Remaining error: closures, missed loops or chain", "",
             f"Kümmerle mean translational error, m (rotational, deg) on the nodes alone (interpolated, gaps up to "
             f"{gap:g} s). `ml_closures` re-solves the chain (motion-model sigmas) with the ML particle's closures; "
             "`ml_right` without its wrong ones (beyond 1 m / 10°); `all_right` with every right converged closure "
             "(0.3 m / 3°); `oracle` with one true closure per true revisit pair.", "",
             "| audit | run | truth | ml | chain | ml_closures | ml_right | all_right | oracle |",
             "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        s = r["scores"]
        cells = " | ".join(f"{s[k][0]:.3f} ({s[k][1]:.2f})" for k in
                           ("truth", "ml", "chain", "ml_closures", "ml_right", "all_right", "oracle"))  # fmt: skip
        lines.append(f"| {r['audit']} | {r['relations_m']:.3f} ({r['relations_deg']:.2f}) | {cells} |")
    lines += ["", "| audit | ML closures (near, wrong) | right converged (held by ML) | wrong converged | "
              "right: heading off chain 50/90/100 % | wrong: 0/10/50 % | chain edges off 0.3 m / 5° | revisit pairs: "
              "chain heading error 50/90/100 % | recall episodes (right held by ML) |", "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        rec = r["recall"]
        lines.append(f"| {r['audit']} | {r['held']} ({r['held_near']}, {r['held_wrong']}) | {r['right_converged']} "
                     f"({r['right_converged_held']}) | {r['wrong_converged']} | {r['right_heading_off_chain_deg']} | "
                     f"{r['wrong_heading_off_chain_deg']} | {r['chain_bad_edges']} | {r['revisit_pairs']}: "
                     f"{r['chain_loop_heading_deg']} | {rec['episodes']} ({rec['held_by_ml']}) |")  # fmt: skip
    lines += ["", "PCM replayed on the chain at the motion model's sigmas × scale: right / wrong closures refuted, of "
              "those the ML particle held and of every converged one:", "",
              "| audit | scale | ML: right refuted | ML: wrong refuted | converged: right refuted | converged: wrong "
              "refuted |", "|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        for scale, v in r["pcm"].items():
            m, c = v["ml"], v["converged"]
            lines.append(f"| {r['audit']} | {scale} | {m['right_refuted']} / {m['right']} | {m['wrong_refuted']} / "
                         f"{m['wrong']} | {c['right_refuted']} / {c['right']} | {c['wrong_refuted']} / {c['wrong']} |")
    for r in rows:
        if r["wrong_held"]:
            lines += ["", f"Wrong closures held by the ML particle, {r['audit']}:", "",
                      "| ref → cur | source | error m (deg) | path m | heading off chain ° | odometry χ² | fitness | "
                      "held by |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
            lines += [f"| {w['ref']} → {w['cur']} | {w['source']} | {w['error_m']:.2f} ({w['error_deg']:.1f}) | "
                      f"{w['path_m']:.0f} | {w['heading_off_chain_deg']:.1f} | {w['odometry_chi2']:.1f} | "
                      f"{w['fitness']} | {w['held_by']} |" for w in r["wrong_held"]]  # fmt: skip
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("audits", nargs="+", type=Path)
    ap.add_argument("--gap", type=float, default=30.0, help="seconds; largest node gap interpolated over")
    ap.add_argument("--pcm-chi2", type=float, default=16.3, help="PCM replay's pairwise bound (closures.pcm_chi2)")
    ap.add_argument("--pcm-scales", default="3,1", help="PCM replay's odometry sigma scales (closures.odometry_sigma_scale)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "remaining_error")
    args = ap.parse_args()
    scales = tuple(float(v) for v in args.pcm_scales.split(","))
    rows = [analyse(p, args.gap, pcm_chi2=args.pcm_chi2, pcm_scales=scales) for p in args.audits]
    text = markdown(rows, args.gap)
    write_results(args.out.with_suffix(".json"), {"gap_s": args.gap, "audits": rows})
    write_results(args.out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
