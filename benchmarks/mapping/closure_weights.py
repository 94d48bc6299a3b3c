"""Do the particles that close a loop gain weight? Each accepted closure's holders against the rest, step by step,
through the resampling (issue 18, item 4).

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.closure_weights --log aces --seed 2 [--set SECTION.FIELD=VALUE ...]
        --out PATH [--apart 300]

Maps the log as :mod:`benchmarks.mapping.closure_audit` does (same bag, config and seed; its truth: a closure is
right within 0.3 m / 3° of the corrected relative pose) and records through a mapper observer (it changes no map),
at every node step and for every particle slot along its lineage (``Resampled.parents``): the closures its pose
graph holds, the laser term of step 4 (:class:`~mapping.trace.ParticleWeighted`), its normalised weight before the
resampling, and, for each long closure (a, b) some particle accepted in the step, the revisited place's likelihood
:func:`mapping.filter.revisit_weight.revisit_log_likelihood` at that particle's estimate — the term
``weights.revisit_closures`` adds (recorded with the option off too: what it would have said).

For every accepted closure: the node step it was first held at, how many particles held it then and at most, how
many never did (the disagreement), the step it was lost at (held by none) or how many hold it at the end, and at the
step it was accepted the holders' weight share, their laser term and revisit term against the others'. Right long
closures (≥ ``--apart`` s between the two nodes) are tabled one by one, the rest summarised. Also the effective sample
size (mean / min over the steps) and the Kümmerle error. Writes OUT.json / OUT.md.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from benchmarks.cli import overrides_needing_out
from benchmarks.mapping.closure_audit import (
    THRESHOLDS, Candidate, Key, audit, audit_parser, closure_key, constraint_keys, right,
)
from benchmarks.provenance import write_results
from mapping.filter.revisit_weight import revisit_log_likelihood
from mapping.filter.weights import effective_sample_size, normalise_log_weights
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import EdgesProposed, MapperEvent, NodeAdded, ParticleWeighted, Resampled


@dataclass
class Step:
    """One node step: per slot its lineage id, held closures, laser term, revisit terms and normalised weight."""

    node: int
    uid: list[int] = field(default_factory=list)
    held: list[frozenset[Key]] = field(default_factory=list)
    laser: list[float] = field(default_factory=list)
    weight: list[float] = field(default_factory=list)
    revisit: dict[tuple[int, int], list[float]] = field(default_factory=dict)
    resampled: tuple[int, ...] | None = None
    ess: float = 0.0


class StepLog:
    """The observer: a :class:`Step` per node (``mapper`` is set by :func:`closure_audit.audit`'s progress)."""

    def __init__(self) -> None:
        self.mapper: SemanticGraphMapper | None = None
        self.steps: list[Step] = []
        self._open: Step | None = None
        self._est: dict[int, np.ndarray] = {}
        self._uid: list[int] = []
        self._next = 0
        self._finish: bool | None = None  # None: touring; False: in the finish round; True: its step recorded

    def __call__(self, ev: MapperEvent) -> None:
        if isinstance(ev, NodeAdded):
            self.close()
            self._open = Step(node=ev.node)
        elif isinstance(ev, ParticleWeighted) and self._open is not None and self.mapper is not None:
            p = self.mapper.particles[ev.particle]
            while len(self._uid) <= ev.particle:
                self._uid.append(self._next)
                self._next += 1
            s = self._open
            s.uid.append(self._uid[ev.particle])
            s.held.append(frozenset(constraint_keys(p)))
            s.laser.append(ev.log_likelihood)
            self._est[ev.particle] = p.est.copy()
        elif isinstance(ev, EdgesProposed) and ev.at_finish and self._finish is None:
            self.close()  # the last node's step; the finish round follows
            self._finish = False
        elif isinstance(ev, Resampled) and self._finish is False:
            self._finish_step(ev)
        elif isinstance(ev, Resampled) and self._open is not None:
            self._open.resampled, self._open.ess = ev.parents, ev.ess
            self.close()
            self._uid = [self._next + i for i in range(len(ev.parents))]
            self._next += len(ev.parents)

    def finish(self) -> None:
        """After the stream: close the last node's step, and the finish round's when it did not resample."""
        self.close()
        if self._finish is not True:
            self._finish_step(None)

    def _finish_step(self, ev: Resampled | None) -> None:
        """One step for the finish round (node = the node count; no laser term): what each particle holds after the
        round, with its weight before any resampling (``ev``)."""
        self._finish = True
        if self.mapper is None:
            return
        ps = self.mapper.particles
        self._open = Step(node=len(self.mapper.nodes), uid=[-1] * len(ps), laser=[0.0] * len(ps),
                          held=[frozenset(constraint_keys(p)) for p in ps])  # fmt: skip
        if ev is not None:
            self._open.resampled, self._open.ess = ev.parents, ev.ess
        self._est = {i: p.est.copy() for i, p in enumerate(ps)}
        self.close()

    def close(self) -> None:
        """End the open step: the weights before any resampling, and the revisit terms of its new long closures."""
        s, self._open = self._open, None
        if s is None or self.mapper is None or len(s.held) != len(self.mapper.particles):
            return
        w = normalise_log_weights([p.log_weight for p in self.mapper.particles])
        s.weight = w.tolist()
        if s.resampled is None:
            s.ess = effective_sample_size(w)
        before = self.steps[-1].held if self.steps else [frozenset()] * len(s.held)
        new = set().union(*s.held) - set().union(*before)
        cfg, store = self.mapper.config.weights, self.mapper.evidence.store
        for a, b in {(min(k[0], k[1]), max(k[0], k[1])) for k in new}:
            if b - a >= cfg.revisit_min_gap:
                s.revisit[(a, b)] = [revisit_log_likelihood(self._est[i], a, b, store=store, config=cfg)
                                     for i in range(len(s.held))]  # fmt: skip
        self.steps.append(s)


def closure_rows(steps: list[Step], cands: dict[Key, Candidate]) -> list[dict]:  # type: ignore[type-arg]
    """One row per closure some particle held at some step's end."""
    first: dict[Key, int] = {}
    for i, s in enumerate(steps):
        for h in s.held:
            for k in h:
                first.setdefault(k, i)
    rows = []
    for key, i0 in sorted(first.items(), key=lambda kv: kv[1]):
        counts = [sum(key in h for h in st.held) for st in steps[i0:]]
        lost = next((steps[i0 + j].node for j, c in enumerate(counts) if c == 0), None)
        s = steps[i0]
        mask = np.array([key in h for h in s.held])
        w, laser = np.array(s.weight), np.array(s.laser)
        pair = (min(key[0], key[1]), max(key[0], key[1]))
        rev = np.array(s.revisit.get(pair, [np.nan] * len(mask)))
        gap = lambda v: round(float(v[mask].mean() - v[~mask].mean()), 2) if (~mask).any() else None  # noqa: E731
        c = cands.get(key)
        last_resample, share_at_resample, laser_sum = None, None, 0.0
        for j in range(i0, len(steps) if lost is None else i0 + counts.index(0)):
            st = steps[j]
            m = np.array([key in h for h in st.held])
            if m.all() or not m.any() or st.uid[0] == -1:
                continue
            laser_sum += float(np.mean(np.array(st.laser)[m]) - np.mean(np.array(st.laser)[~m]))
            if st.resampled is not None:
                last_resample = st
                share_at_resample = round(float(np.array(st.weight)[m].sum()), 3)
        rows.append({
            "ref_node": key[0], "cur_node": key[1], "accepted_at_node": s.node, "holders_at_acceptance": int(mask.sum()),
            "holders_max": int(max(counts)), "particles": len(mask), "lost_at_node": lost,
            "holders_at_end": counts[-1] if lost is None else 0,
            "weight_share_at_acceptance": round(float(w[mask].sum()), 3),
            "in_finish": bool(s.uid and s.uid[0] == -1),
            "laser_gap_at_acceptance": None if s.uid and s.uid[0] == -1 else gap(laser), "revisit_gap_at_acceptance": gap(rev) if pair in s.revisit else None,
            "ess_at_last_resampling_held": round(last_resample.ess, 2) if last_resample is not None else None,
            "weight_share_at_last_resampling": share_at_resample, "laser_gap_summed_while_split": round(laser_sum, 2),
            "truth": c.truth if c is not None else {}, "source": c.source if c is not None else None,
            "right": bool(c is not None and c.truth and right(c, THRESHOLDS[0])),
            "held_by_ml": bool(c is not None and c.held_by_ml), "held_after_last_resampling": c.held_by if c else None,
        })  # fmt: skip
    return rows


def markdown(summary: dict, apart: float) -> str:  # type: ignore[type-arg]
    rows = summary["closures"]
    long_right = [r for r in rows if r["right"] and r["truth"].get("seconds_apart", 0) >= apart]
    lines = [f"# Closure holders' weights, {summary['log']} seed {summary['seed']} "
             f"({' '.join(summary['settings']) or 'defaults'})", "",
             f"Kümmerle {summary['relations_m']} m ({summary['relations_deg']} deg). ESS mean {summary['ess_mean']} / "
             f"min {summary['ess_min']} of {summary['particles']}; resamplings {summary['resamplings']}.", "",
             f"## Right closures ≥ {apart:.0f} s apart ({len(long_right)})", "",
             "Gaps are the holders' mean minus the others' at the step the closure was first held (laser: step 4's "
             "term; revisit: `weights.revisit_closures`' term, measured whether or not it is on); summed while split: "
             "the laser gap over every step some but not all particles held it, until it was lost; 'finish': first "
             "held after the finish round (no laser term); 'end': after the finish round, before its resampling.", "",
             "| closure | s apart | error m / deg | accepted at node | holders then / max / end (of N) | held by ML | lost at node | "
             "holders' weight share | laser gap | revisit gap | laser gap summed while split | ESS, holders' share at "
             "the last resampling while split |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in long_right:
        t = r["truth"]
        lines.append(f"| {r['ref_node']}–{r['cur_node']} | {t['seconds_apart']} | {t['error_m']} / {t['error_deg']} | "
                     f"{'finish' if r['in_finish'] else r['accepted_at_node']} | {r['holders_at_acceptance']} / {r['holders_max']} / "
                     f"{r['holders_at_end']} ({r['particles']}) | {'yes' if r['held_by_ml'] else 'no'} | "
                     f"{r['lost_at_node'] or '–'} | "
                     f"{r['weight_share_at_acceptance']} | {r['laser_gap_at_acceptance']} | "
                     f"{r['revisit_gap_at_acceptance']} | {r['laser_gap_summed_while_split']} | "
                     f"{r['ess_at_last_resampling_held']}, {r['weight_share_at_last_resampling']} |")
    lines += ["", "## Every held closure, by class", "",
              "| class | closures | held by all at some step | lost | mean holders at acceptance | "
              "mean disagreement at acceptance (particles not holding) | mean revisit gap | mean laser gap |",
              "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    classes = {"right ≥ apart": long_right,
               "right < apart": [r for r in rows if r["right"] and r not in long_right],
               "wrong": [r for r in rows if not r["right"] and r["truth"]],
               "unaudited": [r for r in rows if not r["truth"]]}  # fmt: skip
    for name, rs in classes.items():
        if not rs:
            continue
        rg = [r["revisit_gap_at_acceptance"] for r in rs if r["revisit_gap_at_acceptance"] is not None]
        lg = [r["laser_gap_at_acceptance"] for r in rs if r["laser_gap_at_acceptance"] is not None]
        lines.append(f"| {name} | {len(rs)} | {sum(r['holders_max'] == r['particles'] for r in rs)} | "
                     f"{sum(r['lost_at_node'] is not None for r in rs)} | "
                     f"{np.mean([r['holders_at_acceptance'] for r in rs]):.1f} | "
                     f"{np.mean([r['particles'] - r['holders_at_acceptance'] for r in rs]):.1f} | "
                     f"{np.mean(rg) if rg else float('nan'):.2f} | {np.mean(lg) if lg else float('nan'):.2f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = audit_parser(__doc__)
    ap.add_argument("--apart", type=float, default=300.0, help="seconds apart for a long-loop closure")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    overrides = overrides_needing_out(args.set, out_given=True)
    log = StepLog()
    summary, cands = audit(args.log, seed=args.seed, particles=args.particles, overrides=overrides, extra=[log])
    log.finish()
    by_key = {closure_key(c.ref_node, c.cur_node, c.pose): c for c in cands}
    ess = [s.ess for s in log.steps]
    out = {"log": args.log, "seed": args.seed, "particles": args.particles, "settings": args.set,
           "relations_m": summary["relations_m"], "relations_deg": summary["relations_deg"],
           "ess_mean": round(float(np.mean(ess)), 2), "ess_min": round(float(np.min(ess)), 2),
           "resamplings": sum(s.resampled is not None for s in log.steps), "stages": summary["stages"],
           "closures": closure_rows(log.steps, by_key)}  # fmt: skip
    path = Path(args.out)
    write_results(path.with_suffix(".json"), out)
    text = markdown(out, args.apart)
    write_results(path.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    sys.exit(main())
