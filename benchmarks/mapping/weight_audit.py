"""What did each weight term say about the particle that held the right big loops? (issue 18, item 4)

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.weight_audit --log fr079 --seed 2 \
        --audit benchmarks/results/closure_audit_stack_consec_fr079_s2.json [--set SECTION.FIELD=VALUE ...] --out PATH

Maps the log as ``closure_audit`` does (same bag, config and seed: the run is deterministic, so its closures are the
audit's) and records through a mapper observer (:mod:`mapping.trace`; it changes no map), for every particle at
every node, along its lineage (resampling copies the parent's history):

* ``laser``: the weight's laser log-likelihood (:class:`~mapping.trace.ParticleWeighted`), what the filter uses;
* ``far_G``: the same likelihood with the map restricted to nodes at least ``G`` nodes older than the new one
  (``weights.exclude_recent = G``: at 30 or 100 the *earlier pass*), near in the particle's estimate; G = 5 is the
  weight's own rule, so the final map rescored at G = 5 is what ``weights.finish_rescore`` sums;
* ``closure_new``: the round's new closures' χ² term, Σ −(min(χ², 16.3) − 3) / 2 under the re-solved graph
  (``robust_backend.closure_log_likelihood``), which enters the weight only with GNC or calibrated odometry;
* ``closure_set``: the same term over all of the particle's closures at the node (a state, not an increment).

The right big loops are the audit's candidates right at 0.3 m / 3° and at least ``--apart`` s apart. For each final
particle: its cumulative log-weight (which picks the exported ML particle), how many right big loops it holds, and,
against the ML particle since their last common ancestor, each term's summed difference. Writes OUT.json / OUT.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from benchmarks.cli import overrides_needing_out
from benchmarks.data import data_root
from benchmarks.mapping.slam_relations import LOGS
from benchmarks.provenance import write_results
from mapping.config import ParticleConfig, SemmapConfig
from mapping.evaluation.relations import read_relations, relations_error
from mapping.filter.likelihood import map_nodes
from mapping.filter.robust_backend import closure_log_likelihood
from mapping.filter.weights import scan_log_likelihood
from mapping.geometry import transform_points
from mapping.map_export import trajectory
from mapping.pipeline import map_path
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import EdgesAccepted, MapperEvent, ParticleWeighted, Resampled

ROOT = Path(__file__).resolve().parents[2]
GAPS = (5, 30, 100)  # 5: the weight's own map rule (weights.exclude_recent), what weights.finish_rescore sums
BOUND = 16.3


class WeightLog:
    """Per slot, the history of weight terms along its lineage: one record per node."""

    def __init__(self, loops: list[tuple[int, int, np.ndarray]], gaps: tuple[int, ...] = GAPS) -> None:
        self.mapper: SemanticGraphMapper | None = None
        self.loops = loops
        self.gaps = gaps
        self.hist: dict[int, list[dict]] = {}  # type: ignore[type-arg]
        self.uid: dict[int, int] = {}
        self._next_uid = 0
        self._pending: dict[int, float] = {}

    def _uid(self, slot: int) -> int:
        if slot not in self.uid:
            self.uid[slot] = self._next_uid
            self._next_uid += 1
        return self.uid[slot]

    def __call__(self, ev: MapperEvent) -> None:
        if isinstance(ev, EdgesAccepted) and ev.accepted:
            assert self.mapper is not None
            g = self.mapper.particles[ev.particle].poses
            pos = [i for i, r in enumerate(g.factors) if r.kind == "constraint"][-len(ev.accepted):]
            v = sum(closure_log_likelihood(g.chi2(i), BOUND) for i in pos)
            self._pending[ev.particle] = self._pending.get(ev.particle, 0.0) + v
        elif isinstance(ev, ParticleWeighted):
            rec = {"k": ev.node, "uid": self._uid(ev.particle), "laser": ev.log_likelihood,
                   "closure_new": self._pending.pop(ev.particle, 0.0), "closure_set": 0.0}  # fmt: skip
            for gap in self.gaps:
                rec[f"far_{gap}"] = 0.0
            if self.mapper is not None:  # set after the first node (map_path's progress callback)
                p = self.mapper.particles[ev.particle]
                for gap in self.gaps:
                    rec[f"far_{gap}"] = self._far(p.est, ev.node, gap)
                g = p.poses
                rec["closure_set"] = closure_set(p)
                rec["right_big"] = holds(p, self.loops)
            self.hist.setdefault(ev.particle, []).append(rec)
        elif isinstance(ev, Resampled):
            old_hist, old_uid = self.hist, self.uid
            self.hist, self.uid = {}, {}
            for slot, parent in enumerate(ev.parents):
                self.hist[slot] = list(old_hist.get(parent, []))
                self.uid[slot] = self._next_uid
                self._next_uid += 1
            del old_uid

    def _far(self, est: np.ndarray, k: int, gap: int) -> float:
        assert self.mapper is not None
        cfg = self.mapper.config.weights
        near = map_nodes(est, k, exclude=gap, config=cfg)  # the weight's own map rule, `gap` nodes back
        if near.size == 0:
            return 0.0
        nodes = self.mapper.evidence.store.nodes
        world = np.vstack([transform_points(est[n], nodes[n].points) for n in near])
        return scan_log_likelihood(nodes[k].points, est[k], world, config=cfg, tree=cKDTree(world))


def closure_set(p) -> float:  # type: ignore[no-untyped-def]
    g = p.poses
    cons = [i for i, r in enumerate(g.factors) if r.kind == "constraint"]
    return float(sum(closure_log_likelihood(g.chi2(i), BOUND) for i in cons))


def right_big(audit: dict, apart: float) -> list[tuple[int, int, np.ndarray]]:  # type: ignore[type-arg]
    out = []
    for c in audit["candidates"]:
        t = c["truth"]
        if c["accepted"] and t and t["error_m"] <= 0.3 and t["error_deg"] <= 3.0 and t["seconds_apart"] >= apart:
            out.append((c["ref_node"], c["cur_node"], np.asarray(c["pose"], dtype=float)))
    return out


def holds(p, loops) -> int:  # type: ignore[no-untyped-def]
    cons = [(r.keys, np.asarray(r.measurement)) for r in p.poses.factors if r.kind == "constraint"]
    return sum(any(k == (a, b) and np.abs(m - pose).max() < 1e-4 for k, m in cons) for a, b, pose in loops)


def terms_since(h: list[dict], since: int) -> dict[str, float]:  # type: ignore[type-arg]
    keys = ["laser", "closure_new"] + [k for k in h[0] if k.startswith("far_")]
    return {k: round(float(sum(r[k] for r in h[since:])), 2) for k in keys}


def divergence(a: list[dict], b: list[dict]) -> int:  # type: ignore[type-arg]
    """Index of the first record where two lineages differ (their last common ancestor's records end there)."""
    n = min(len(a), len(b))
    for i in range(n):
        if a[i]["uid"] != b[i]["uid"]:
            return i
    return n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--log", required=True, choices=sorted(LOGS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--audit", required=True, help="closure_audit JSON of the same log, seed and settings")
    ap.add_argument("--apart", type=float, default=300.0, help="seconds apart for a 'big' loop")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    overrides = overrides_needing_out(args.set, out_given=True)
    audit = json.loads(Path(args.audit).read_text())
    loops = right_big(audit, args.apart)
    base = data_root() / "carmen_slam_benchmark"
    cfg = SemmapConfig(particles=ParticleConfig(count=args.particles, seed=args.seed)).with_overrides(overrides)
    log = WeightLog(loops)

    def progress(mapper: SemanticGraphMapper) -> None:
        log.mapper = mapper

    mapper, _ = map_path(base / LOGS[args.log], config=cfg, observers=[log], progress=progress)
    rel = relations_error(trajectory(mapper), read_relations(base / "relations" / f"{args.log}.relations"))
    ml = mapper.ml_particle()
    ml_h = log.hist[ml.id]
    rows = []
    for p in mapper.particles:
        h = log.hist[p.id]
        since = divergence(h, ml_h)
        mine, theirs = terms_since(h, since), terms_since(ml_h, since) if since < len(ml_h) else {}
        rows.append({
            "particle": p.id, "ml": p is ml, "cumulative": round(p.cumulative, 2), "right_big_held": holds(p, loops),
            "closures": sum(r.kind == "constraint" for r in p.poses.factors),
            "diverged_at_node": h[since]["k"] if since < len(h) else None,
            "since_divergence": mine, "ml_since_divergence": theirs,
            "closure_set_final": round(h[-1]["closure_set"], 2),
            "ml_closure_set_final": round(ml_h[-1]["closure_set"], 2),
            "right_big_at_last_node": h[-1].get("right_big", 0),
            "closure_set_after_finish": round(closure_set(p), 2),
            **{f"rescore_far_{g}": round(sum(log._far(p.est, k, g) for k in range(len(mapper.nodes))), 1)
               for g in GAPS},
        })  # fmt: skip
    summary = {"log": args.log, "seed": args.seed, "settings": args.set,
               "relations_m": round(rel.translation_m.mean, 4),
               "audit_relations_m": audit.get("relations_m"), "right_big_loops": len(loops),
               "loops": [(a, b) for a, b, _ in loops], "particles": rows}  # fmt: skip
    out = Path(args.out)
    write_results(out.with_suffix(".json"), summary)
    lines = [f"# Weight terms, {args.log} seed {args.seed} ({' '.join(args.set) or 'defaults'})", "",
             f"Kümmerle {summary['relations_m']} m (audit {summary['audit_relations_m']}); right loops ≥ "
             f"{args.apart:.0f} s apart in the audit: {len(loops)}.", "",
             "Each term summed since the particle's lineage parted from the ML particle's (particle − ML).", "",
             "| particle | cumulative | right big loops held (at the last node) | closures | parted at node | laser | "
             + " | ".join(f"far {g}" for g in GAPS) + " | closure χ² term (new) | closure-set term, last node | "
             "closure-set term after finish | " + " | ".join(f"final map rescored, far {g}" for g in GAPS) + " |",
             "|" + "---|" * (9 + 2 * len(GAPS))]  # fmt: skip
    for r in sorted(rows, key=lambda r: -r["cumulative"]):
        a, b = r["since_divergence"], r["ml_since_divergence"]
        diff = {k: round(a[k] - b.get(k, 0.0), 1) for k in a}
        lines.append(f"| {r['particle']}{' (ML)' if r['ml'] else ''} | {r['cumulative']} | {r['right_big_held']} "
                     f"({r['right_big_at_last_node']}) | {r['closures']} | {r['diverged_at_node']} | {diff['laser']} | "
                     + " | ".join(str(diff[f'far_{g}']) for g in GAPS)
                     + f" | {diff['closure_new']} | {r['closure_set_final']} | {r['closure_set_after_finish']} | "
                     + " | ".join(str(r[f'rescore_far_{g}']) for g in GAPS) + " |")
    text = "\n".join(lines) + "\n"
    write_results(out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    sys.exit(main())
