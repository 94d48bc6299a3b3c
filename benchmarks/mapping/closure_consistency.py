"""What would a consistency test say about each closure a round accepts? PCM against the particle's other closures
and the χ² against the particle's own graph, tour and finish round apart (issue 18, ``closures.finish_graph_chi2``).

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.closure_consistency --log intel --seed 2
        [--set SECTION.FIELD=VALUE ...] --out PATH [--min-gap 30]

Maps the log as :mod:`benchmarks.mapping.closure_audit` does (same bag, config and seed; its truth: a closure is right
within 0.3 m / 3° of the corrected relative pose) and records through a mapper observer (it changes no map; the
relative covariances it asks iSAM2 for are those the finish test reads) for every closure a particle's round newly
holds, spanning at least ``--min-gap`` nodes: the node step (or the finish round), the particle, its cycle χ² with
dead reckoning alone and with each other closure of the particle (PCM's :func:`~mapping.filter.closure_verification.
cycle_chi2` on the motion-model chain at ``closures.odometry_sigma_scale``; the largest, and the pairs whose ends lie
nearest along the chain), and its χ² against the particle's graph before the round
(:func:`mapping.filter.finish_consistency.graph_chi2`, with the pose disagreement in m / deg and the graph's relative
standard deviations). Also every match ``closures.finish_graph_chi2`` refused (:class:`~mapping.trace.ClosureRefused`,
test ``finish_graph``). Writes OUT.json / OUT.md.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from benchmarks.cli import overrides_needing_out
from benchmarks.mapping.closure_audit import Key, audit, audit_parser, closure_key, constraint_keys
from benchmarks.provenance import write_results
from mapping.filter.closure_verification import Closure, OdometryChain, cycle_chi2, odometry_chi2
from mapping.filter.finish_consistency import body_frame, graph_chi2
from mapping.filter.pose_graph import FactorRecord
from mapping.geometry import between, wrap_angle
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import ClosureRefused, EdgesAccepted, EdgesProposed, MapperEvent, MatchChecked

NEAREST = 4  # pairs listed per closure, nearest along the chain first


def _closure(r: FactorRecord) -> Closure:
    return Closure(r.keys[0], r.keys[1], np.asarray(r.measurement, dtype=float), np.linalg.inv(r.information))


class ConsistencyLog:
    """Every long closure a round newly holds, with PCM's and the graph's verdict on it (``mapper`` is set before
    the first round, as :class:`~benchmarks.mapping.closure_audit.ClosureLog`'s)."""

    def __init__(self, min_gap: int) -> None:
        self.mapper: SemanticGraphMapper | None = None
        self.min_gap = min_gap
        self.rows: list[dict] = []  # type: ignore[type-arg]
        self.refused: list[dict] = []  # type: ignore[type-arg]
        self._before: dict[int, set[Key]] = {}
        self._graph: dict[tuple[int, Key], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._chain: OdometryChain | None = None
        self._finish = False

    def _odometry(self) -> OdometryChain:
        m = self.mapper
        assert m is not None
        if self._chain is None:
            self._chain = OdometryChain(config=m.config.pose_graph, sigma_scale=m.config.closures.odometry_sigma_scale)
        while len(self._chain) < len(m.evidence.nodes):
            self._chain.append(m.evidence.store.odometry_edge(len(self._chain))[0])
        return self._chain

    def __call__(self, ev: MapperEvent) -> None:
        m = self.mapper
        if isinstance(ev, EdgesProposed):
            assert m is not None
            self._finish |= ev.at_finish
            self._before[ev.particle] = constraint_keys(m.particles[ev.particle])
        elif isinstance(ev, MatchChecked) and ev.proposal == "edge" and ev.converged:
            assert m is not None
            p = m.particles[ev.particle]  # before the round's constraints: the graph the finish test reads
            self._graph[(ev.particle, closure_key(ev.ref_node, ev.cur_node, ev.pose))] = (
                p.est.copy(), np.array(ev.pose), p.poses.relative_covariance(ev.ref_node, ev.cur_node))
        elif isinstance(ev, ClosureRefused) and ev.test == "finish_graph":
            self.refused.append({"particle": ev.particle, "a": ev.ref_node, "b": ev.cur_node,
                                 "pose": list(ev.pose), "chi2": round(ev.value, 2)})
        elif isinstance(ev, EdgesAccepted):
            assert m is not None
            self._accepted(ev.particle, m)

    def _accepted(self, particle: int, m: SemanticGraphMapper) -> None:
        p = m.particles[particle]
        new = constraint_keys(p) - self._before.pop(particle, set())
        records = [r for r in p.poses.factors if r.kind == "constraint"]
        keys = [closure_key(*r.keys, r.measurement) for r in records]
        chain = self._odometry() if new else None
        for r, k in zip(records, keys):
            if k not in new or abs(r.keys[0] - r.keys[1]) < self.min_gap:
                continue
            assert chain is not None
            c = _closure(r)
            lo, hi = sorted((c.a, c.b))
            pairs = []
            for o, ko in zip(records, keys):
                if ko != k:
                    a2, b2 = sorted(o.keys)
                    pairs.append((abs(lo - a2) + abs(hi - b2), round(cycle_chi2(chain, c, _closure(o)), 2), a2, b2))
            pairs.sort()
            row = {"node": len(m.nodes) - 1, "finish": self._finish, "particle": particle, "a": c.a, "b": c.b,
                   "pose": [round(float(v), 9) for v in c.measurement],
                   "odometry_chi2": round(odometry_chi2(chain, c), 2),
                   "pcm_max_chi2": max((q[1] for q in pairs), default=None), "pcm_nearest": pairs[:NEAREST]}
            seen = self._graph.get((particle, k))
            if seen is not None:
                est, z, cov = seen
                e = between(between(est[c.a], est[c.b]), z)
                body = body_frame(cov, float(est[c.b][2]))
                row.update(graph_chi2=round(graph_chi2(est, c.a, c.b, z, cov, c.covariance), 2),
                           graph_m=round(float(np.hypot(e[0], e[1])), 3),
                           graph_deg=round(abs(math.degrees(wrap_angle(float(e[2])))), 2),
                           graph_sd_m=round(float(np.sqrt(body[0, 0] + body[1, 1])), 3),
                           graph_sd_deg=round(math.degrees(math.sqrt(body[2, 2])), 2))  # fmt: skip
            self.rows.append(row)
        self._graph = {kk: v for kk, v in self._graph.items() if kk[0] != particle}


def markdown(out: dict) -> str:  # type: ignore[type-arg]
    lines = [f"# Closure consistency, {out['log']} seed {out['seed']} ({' '.join(out['settings'])})", "",
             f"Kümmerle {out['relations_m']} m. Long closures (≥ {out['min_gap']} nodes) as each particle's round "
             "newly held them; PCM: cycle χ² with dead reckoning alone and with the particle's other closures "
             "(the largest; the pairs nearest along the chain: span in nodes, χ², pair); graph: χ² against the "
             "particle's graph before the round, the disagreement and the graph's relative sd. Right: 0.3 m / 3°.",
             "", "| step | particle | closure | error m / deg | right | odometry χ² | PCM max χ² | PCM nearest | "
             "graph χ² | graph m / deg | graph sd m / deg |", "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in out["rows"]:
        t = r.get("truth", {})
        near = "; ".join(f"{s}: {x} ({a}–{b})" for s, x, a, b in r["pcm_nearest"])
        lines.append(f"| {'finish' if r['finish'] else r['node']} | {r['particle']} | {r['a']}–{r['b']} | "
                     f"{t.get('error_m')} / {t.get('error_deg')} | {'y' if r.get('right') else 'n'} | "
                     f"{r['odometry_chi2']} | {r['pcm_max_chi2']} | {near} | {r.get('graph_chi2')} | "
                     f"{r.get('graph_m')} / {r.get('graph_deg')} | {r.get('graph_sd_m')} / {r.get('graph_sd_deg')} |")
    lines += ["", f"`closures.finish_graph_chi2` refused {len(out['refused'])} matches:", ""]
    lines += [f"- particle {r['particle']}: {r['a']}–{r['b']}, χ² {r['chi2']}" for r in out["refused"]]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = audit_parser(__doc__)
    ap.add_argument("--min-gap", type=int, default=30, help="nodes between a closure's two nodes to list it")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    overrides = overrides_needing_out(args.set, out_given=True)
    log = ConsistencyLog(args.min_gap)
    summary, cands = audit(args.log, seed=args.seed, particles=args.particles, overrides=overrides, extra=[log])
    truth = {closure_key(c.ref_node, c.cur_node, c.pose): c for c in cands}
    for r in log.rows:
        c = truth.get(closure_key(r["a"], r["b"], r["pose"]))
        if c is not None:
            r["truth"] = c.truth
            r["right"] = bool(c.truth) and c.truth["error_m"] <= 0.3 and c.truth["error_deg"] <= 3.0
    out = {"log": args.log, "seed": args.seed, "particles": args.particles, "settings": args.set,
           "min_gap": args.min_gap, "relations_m": summary["relations_m"], "rows": log.rows,
           "refused": log.refused}
    path = Path(args.out)
    write_results(path.with_suffix(".json"), out)
    text = markdown(out)
    write_results(path.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    sys.exit(main())
