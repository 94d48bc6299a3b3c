"""Which closures the robust back end rejects on a real log, and why (issue 18 item 3).

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.robust_diagnosis --only intel --seeds 2 \
        [--set SECTION.FIELD=VALUE ...] [--scales 1,3] --out benchmarks/results/robust_diagnosis_intel_s2

Maps the log as ``benchmarks.mapping.slam_relations`` does (``robust_backend.method=gnc`` unless ``--set``
says otherwise) and watches the mapper (:class:`mapping.trace.ClosuresRevised`, nothing patched). For every
closure a robust solve rejects it records, read from the particle's pose graph before the closure leaves it:

* ``chi2_alone_registered`` / ``chi2_alone_model``: the closure's χ² at the least-squares optimum of the prior,
  the odometry chain and this closure alone, with the registered edges' own information and with the motion
  model's sigmas × each of ``--scales`` (``PoseGraph.motion_model_records``): how hard the odometry resists it;
* ``weight_model``: its GNC weight on the particle's whole graph with the motion model's odometry at each scale
  (``gnc_weights(..., odometry_sigma_scale=scale)``), i.e. whether ``robust_backend.odometry_sigma_scale`` keeps it;
* ``truth_xy_m`` / ``truth_deg``: where the Radish corrected log (``radish_corrected_logs``, SLAM-corrected poses,
  time offset fitted to the Kümmerle relations: 0.05 m against them) puts node b in node a's frame, against the
  closure's measurement; ``right`` when within 0.5 m and 5°.

The ML particle's closures at the end get the same truth check, and the trajectory the Kümmerle relations error
(as ``slam_relations`` scores it). Writes OUT.json / OUT.md.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.robust_diagnosis --only intel --chain --out OUT

skips the filter: it builds the tour's nodes and registered odometry edges as every particle shares them
(``NodeBuilder``, ``NodeStore``) and, for every pair of nodes at least 30 apart that the corrected log puts within
1.5 m and 45° of each other (a true loop closure), the χ² of the odometry chain's relative pose against the truth
under the chain's covariance (first order) plus a region edge's covariance floor, with the registered edges'
sigmas, with the motion model's × each scale and (``--set pose_graph.odometry_heading_sigma_scale=S``) with the
registered sigmas calibrated by it; ``aces`` too (its corrected log, held out of the fit). A calibrated model gives a
median near 2.4 (χ², 3 dof) and 5 % above 7.81.
"""

from __future__ import annotations

import argparse
import gzip
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import gtsam
import numpy as np
from numpy.typing import NDArray

from benchmarks.data import data_root
from benchmarks.cli import config_overrides
from benchmarks.mapping.slam_relations import LOGS
from benchmarks.provenance import write_results
from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.node_store import NodeStore
from mapping.filter.nodes import NodeBuilder
from mapping.filter.pose_graph import FactorRecord, PoseGraph, calibrated_sigmas, gtsam_factor, odometry_sigmas
from mapping.geometry import between, compose, inverse, wrap_angle
from mapping.evaluation.relations import read_relations, relations_error
from mapping.io.sources import open_events
from mapping.map_export import trajectory
from mapping.odometry import posed_scans
from mapping.pipeline import map_path
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import ClosuresRevised, MapperEvent

FloatArray = NDArray[np.float64]
# Corrected log of each benchmark log, and the offset (s) from its relative stamps to the bag's: fitted by
# minimising the corrected trajectory's Kümmerle error (intel 0.055 m over 230 relations, fr079 0.050 m over 1685).
# ACES: the offset of benchmarks.mapping.closure_audit (the raw scan with the same ranges; 440 of 440 matched).
TRUTH = {"intel": ("intel-corrected.log.gz", 976052857.50), "fr079": ("freiburg-079-corrected.log.gz", 1211.35),
         "aces": ("aces-corrected.log.gz", 70.18)}
RIGHT_XY, RIGHT_DEG = 0.5, 5.0


class CorrectedLog:
    """SLAM-corrected FLASER poses of a Radish log, looked up by bag time (linear between scans)."""

    def __init__(self, path: Path, offset: float) -> None:
        t, poses = [], []
        with gzip.open(path, "rt") as f:
            for line in f:
                if line.startswith("FLASER") and not line.startswith("FLASER message"):
                    v = line.split()
                    n = int(v[1])
                    poses.append([float(x) for x in v[2 + n : 5 + n]])
                    t.append(float(v[8 + n]) + offset)
        order = np.argsort(t, kind="stable")
        self.t, self.poses = np.asarray(t)[order], np.asarray(poses)[order]

    def at(self, t: float, gap: float = 8.0) -> FloatArray | None:
        i = int(np.searchsorted(self.t, t))
        if i == 0 or i >= len(self.t) or self.t[i] - self.t[i - 1] > gap:
            return None
        w = (t - self.t[i - 1]) / (self.t[i] - self.t[i - 1])
        a, b = self.poses[i - 1], self.poses[i]
        th = a[2] + w * float(wrap_angle(b[2] - a[2]))
        return np.array([a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), th])


@dataclass
class Verdict:
    particle: int
    nodes: int
    a: int
    b: int
    old: bool
    chi2: float
    weight: float
    chi2_alone_registered: float
    chi2_alone_model: dict[str, float]
    weight_model: dict[str, float]
    truth_xy_m: float | None
    truth_deg: float | None
    right: bool | None


def _alone_chi2(records: list[FactorRecord], closure: FactorRecord, start: dict[int, FloatArray]) -> float:
    """χ² of ``closure`` at the least-squares optimum of the prior and odometry ``records`` plus it (no kernels)."""
    graph = gtsam.NonlinearFactorGraph()
    for r in [*(r for r in records if r.kind != "constraint"), closure]:
        graph.add(gtsam_factor(FactorRecord(r.kind, r.keys, r.measurement, r.information, None)))
    values = gtsam.Values()
    for k, pose in start.items():
        values.insert(k, gtsam.Pose2(*(float(v) for v in pose)))
    result = gtsam.LevenbergMarquardtOptimizer(graph, values).optimize()
    return 2.0 * float(gtsam_factor(FactorRecord("constraint", closure.keys, closure.measurement,
                                                 closure.information, None)).error(result))


class RejectionLog:
    """Observer: a :class:`Verdict` for each closure a robust solve rejects (module docstring)."""

    def __init__(self, scales: list[float], truth: CorrectedLog | None) -> None:
        self.scales, self.truth = scales, truth
        self.mapper: SemanticGraphMapper | None = None
        self.verdicts: list[Verdict] = []

    def truth_error(self, a: int, b: int, z: FloatArray) -> tuple[float | None, float | None, bool | None]:
        if self.truth is None or self.mapper is None:
            return None, None, None
        pa, pb = self.truth.at(self.mapper.nodes[a].t), self.truth.at(self.mapper.nodes[b].t)
        if pa is None or pb is None:
            return None, None, None
        e = between(between(pa, pb), z)
        xy, deg = float(math.hypot(e[0], e[1])), abs(math.degrees(float(wrap_angle(e[2]))))
        return round(xy, 3), round(deg, 2), bool(xy < RIGHT_XY and deg < RIGHT_DEG)

    def __call__(self, event: MapperEvent) -> None:
        if not isinstance(event, ClosuresRevised) or not event.rejected or self.mapper is None:
            return
        graph: PoseGraph = self.mapper.particles[event.particle].poses
        start = dict(zip(graph.keys, graph.estimate_array()))
        model = {f"{s:g}": graph.motion_model_records(s) for s in self.scales}
        bound = self.mapper.config.robust_backend.chi2
        weights = {f"{s:g}": graph.gnc_weights(bound, odometry_sigma_scale=s) for s in self.scales}
        at = {r.keys: i for i, r in enumerate(graph.factors) if r.kind == "constraint"}
        for c in event.rejected:
            rec = FactorRecord("constraint", (c.a, c.b), np.array(c.measurement), np.reshape(c.information, (3, 3)))
            xy, deg, right = self.truth_error(c.a, c.b, rec.measurement)
            self.verdicts.append(Verdict(
                particle=event.particle, nodes=len(graph), a=c.a, b=c.b, old=c.old, chi2=round(c.chi2, 1),
                weight=round(c.weight, 3), chi2_alone_registered=round(_alone_chi2(graph.factors, rec, start), 2),
                chi2_alone_model={s: round(_alone_chi2(m, rec, start), 2) for s, m in model.items()},
                weight_model={s: round(w.get(at.get((c.a, c.b), -1), float("nan")), 3) for s, w in weights.items()},
                truth_xy_m=xy, truth_deg=deg, right=right,
            ))  # fmt: skip


def _chain_chi2(edges: list[tuple[FloatArray, FloatArray]], a: int, b: int, truth_rel: FloatArray,
                floor: FloatArray) -> float:
    """χ² of the composed edges a+1..b (relative pose, sigmas) against ``truth_rel``; first-order covariance of
    the composition (right perturbations: Σ ← Ad(e⁻¹) Σ Ad(e⁻¹)ᵀ + Σ_e) plus ``floor`` (3, 3)."""
    rel, cov = np.zeros(3), np.zeros((3, 3))
    for k in range(a + 1, b + 1):
        e, sig = edges[k]
        x, y, th = inverse(e)
        c, s = math.cos(th), math.sin(th)
        ad = np.array([[c, -s, y], [s, c, -x], [0.0, 0.0, 1.0]])
        cov = ad @ cov @ ad.T + np.diag(np.asarray(sig) ** 2)
        rel = compose(rel, e)
    err = between(truth_rel, rel)
    err[2] = float(wrap_angle(err[2]))
    return float(err @ np.linalg.solve(cov + floor, err))


def chain_calibration(log: str, scales: list[float], cfg: SemmapConfig | None = None) -> dict[str, object]:
    """The ``--chain`` check of the module docstring on one log; with ``pose_graph.odometry_heading_sigma_scale`` set
    in ``cfg`` also the registered edges calibrated by it (:func:`~mapping.filter.pose_graph.calibrated_sigmas`)."""
    base = data_root()
    name, offset = TRUTH[log]
    truth = CorrectedLog(base / "radish_corrected_logs" / name, offset)
    cfg = cfg or SemmapConfig()
    builder, store = NodeBuilder(spacing=cfg.nodes.spacing), NodeStore(cfg)
    for scan, odom in posed_scans(open_events(base / "carmen_slam_benchmark" / LOGS[log])):
        node, _ = builder.push(scan, odom)
        if node is not None:
            store.add_node(node)
    n = len(store.nodes)
    edges = [store.odometry_edge(k) for k in range(n)]
    models = {f"{s:g}": [(e, s * odometry_sigmas(e, config=cfg.pose_graph)) for e, _ in edges] for s in scales}
    at = [truth.at(node.t) for node in store.nodes]
    top = cfg.region_match
    floor = np.diag([top.sigma_xy**2, top.sigma_xy**2, top.sigma_theta**2])
    pairs = [(a, b) for a in range(n) for b in range(a + 30, n) if at[a] is not None and at[b] is not None
             and np.hypot(*(at[a][:2] - at[b][:2])) < 1.5 and abs(float(wrap_angle(at[a][2] - at[b][2]))) < math.pi / 4]
    pairs = pairs[:: max(1, len(pairs) // 400)]
    out: dict[str, object] = {"log": log, "nodes": n, "pairs": len(pairs)}
    chains = [("registered", edges), *((f"model x{s}", m) for s, m in models.items())]
    heading = cfg.pose_graph.odometry_heading_sigma_scale
    if heading is not None:
        chains.append((f"registered, heading x{heading:g}",
                       [(e, calibrated_sigmas(sig, config=cfg.pose_graph)) for e, sig in edges]))
    for label, chain in chains:
        chi = np.array([_chain_chi2(chain, a, b, between(at[a], at[b]), floor) for a, b in pairs])
        out[label] = {"median": round(float(np.median(chi)), 2), "p90": round(float(np.percentile(chi, 90)), 2),
                      "above_7.81": round(float(np.mean(chi > 7.81)), 3),  # the 95 % bound (3 dof)
                      "above_16.3": round(float(np.mean(chi > 16.3)), 3)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", required=True, help="one of " + ",".join(LOGS))
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--scales", default="1,3", help="motion-model sigma scales compared (3: PCM's default)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE")
    ap.add_argument("--chain", action="store_true", help="only the odometry chain's calibration (no filter)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    if args.chain:
        result = chain_calibration(args.only, [float(s) for s in args.scales.split(",")],
                                   SemmapConfig().with_overrides(config_overrides(args.set)))
        print(json.dumps(result), flush=True)
        write_results(Path(args.out).with_suffix(".json"), result, indent=1)
        return
    overrides = {"robust_backend.method": "gnc", **config_overrides(args.set)}
    base = data_root()
    rows = []
    for seed in (int(s) for s in args.seeds.split(",")):
        truth = None
        if args.only in TRUTH:
            name, offset = TRUTH[args.only]
            truth = CorrectedLog(base / "radish_corrected_logs" / name, offset)
        scales = [float(s) for s in args.scales.split(",")]
        log = RejectionLog(scales, truth)

        def hold(mapper: SemanticGraphMapper, log: RejectionLog = log) -> None:
            log.mapper = mapper

        cfg = SemmapConfig(particles=ParticleConfig(count=args.particles, seed=seed)).with_overrides(overrides)
        bench = base / "carmen_slam_benchmark"
        mapper, _ = map_path(bench / LOGS[args.only], config=cfg, observers=[log], progress=hold)
        log.mapper = mapper
        ml = mapper.ml_particle()
        rel = relations_error(trajectory(mapper), read_relations(bench / "relations" / f"{args.only}.relations"))
        final = []
        for f in ml.poses.factors:
            if f.kind == "constraint":
                xy, deg, right = log.truth_error(f.keys[0], f.keys[1], f.measurement)
                final.append({"a": f.keys[0], "b": f.keys[1], "truth_xy_m": xy, "truth_deg": deg, "right": right})
        rows.append({"log": args.only, "seed": seed, "settings": args.set, "scales": args.scales,
                     "trans_mean_m": round(rel.translation_m.mean, 4), "rot_mean_deg": round(rel.rotation_deg.mean, 3),
                     "relations_used": rel.used, "ess_mean": round(float(np.mean(mapper.ess_history)), 2),
                     "ess_min": round(float(np.min(mapper.ess_history)), 2),
                     "ml_particle": ml.id, "ml_closures_refuted": ml.closures_refuted,
                     "rejected": [asdict(v) for v in log.verdicts], "ml_final_closures": final})
        print(json.dumps(rows[-1]), flush=True)
    out = Path(args.out)
    write_results(out.with_suffix(".json"), rows, indent=1)
    lines = [f"# Closures the robust back end rejected ({args.only}, seeds {args.seeds}, {' '.join(args.set)}; "
             f"motion model x {args.scales})", ""]
    for r in rows:
        v = r["rejected"]
        right = [x for x in v if x["right"]]
        lines += [
            f"## seed {r['seed']}", "",
            f"- Kümmerle mean translational error {r['trans_mean_m']} m ({r['rot_mean_deg']}°, {r['relations_used']} "
            f"relations; as benchmarks.mapping.slam_relations scores it), ESS mean / min "
            f"{r['ess_mean']} / {r['ess_min']}",
            f"- rejections (all particles): {len(v)}; right by the corrected log: {len(right)}, wrong: "
            f"{sum(x['right'] is False for x in v)}, unknown: {sum(x['right'] is None for x in v)}",
            f"- right ones with χ² alone > bound under the registered odometry: "
            f"{sum(x['chi2_alone_registered'] > 16.3 for x in right)}",
            *(f"- motion model × {s}: right ones with χ² alone > bound "
              f"{sum(x['chi2_alone_model'][s] > 16.3 for x in right)}, right ones kept (weight ≥ ½) by GNC "
              f"{sum(x['weight_model'][s] >= 0.5 for x in right)}, wrong ones kept "
              f"{sum(x['weight_model'][s] >= 0.5 for x in v if x['right'] is False)}"
              for s in (f"{float(t):g}" for t in r["scales"].split(","))),
            f"- the ML particle's final closures: {len(r['ml_final_closures'])}, right "
            f"{sum(bool(x['right']) for x in r['ml_final_closures'])}, wrong "
            f"{sum(x['right'] is False for x in r['ml_final_closures'])}", "",
            "| particle | nodes | a | b | old | χ² | w | χ² alone, registered | χ² alone, model (× scale) "
            "| w, model (× scale) | truth m | truth ° | right |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        lines += [f"| {x['particle']} | {x['nodes']} | {x['a']} | {x['b']} | {x['old']} | {x['chi2']} | {x['weight']} "
                  f"| {x['chi2_alone_registered']} | {x['chi2_alone_model']} | {x['weight_model']} | {x['truth_xy_m']} "
                  f"| {x['truth_deg']} | {x['right']} |" for x in v]
        lines.append("")
    write_results(out.with_suffix(".md"), "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
