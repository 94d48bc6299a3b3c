"""Which of a run's closures would the chain tests refuse? The closures of a closure audit checked offline against
the run's own dead-reckoned chain (issue 18).

    python -m benchmarks.mapping.chain_verification AUDIT.json [--scales 3,1,0.5] [--chi2 16.3] [--readmit SPAN
        [--pair-nodes K]] [--out PATH]

Reads the JSON a closure audit wrote (``benchmarks/mapping/closure_audit.py``: every candidate with its truth, the
nodes' chain poses ``node_chain``) and, for each odometry sigma scale ``s`` (``closures.odometry_sigma_scale``),
builds the chain the verifier builds (:class:`~mapping.filter.closure_verification.OdometryChain`, the motion model's
sigmas × s) and asks of the accepted closures, and of those the ML particle holds at the end:

* the odometry check (:func:`~mapping.filter.closure_verification.odometry_refuted`, ``closures.odometry_chi2``):
  which closures, each against the chain between its own two nodes, exceed ``--chi2``;
* PCM (:class:`~mapping.filter.closure_verification.ClosureVerifier`, ``closures.pcm_chi2``): which fall outside the
  largest pairwise-consistent set, the closures taken all at once in the order they arrived.

With ``--readmit SPAN`` (``closures.readmit_revisit_nodes``; ``--pair-nodes K`` for ``closures.pcm_pair_nodes``) it
also replays the closures one at a time in arrival order and compares PCM decided at arrival (a refused closure is
gone: :meth:`~mapping.filter.closure_verification.ClosureVerifier.refuted` over the kept ones and the new one) with
the choice per revisit over every closure seen so far (:func:`~mapping.filter.closure_readmission.readmitted`).
The closures of all particles are pooled (the audit's "accepted"), so a node pair some particles matched counts once
per distinct measurement.

Each closure is taken at the constraint floor (``region_match.sigma_xy`` / ``sigma_theta``), not its ICP
information (the audit does not keep it). This is a what-if on one run's closures, not a run with the test on: a
refused closure changes what the filter proposes next. Right = the audit's 0.3 m / 3°. Writes OUT.json and OUT.md
(default: beside AUDIT, ``_chain_verification``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from benchmarks.mapping.closure_audit import THRESHOLDS, is_right
from benchmarks.provenance import write_results
from mapping.config import PoseGraphConfig, RegionMatchConfig
from mapping.filter.closure_readmission import readmitted, revisit_groups
from mapping.filter.closure_verification import Closure, ClosureVerifier, OdometryChain, odometry_refuted
from mapping.filter.local_pcm import LocalClosureVerifier
from mapping.geometry import between

FloatArray = NDArray[np.float64]
FAR_M = 1.0  # a wrong closure this far off the truth is another place, not a near miss


def chain_of(poses: ArrayLike, *, scale: float, config: PoseGraphConfig | None = None) -> OdometryChain:
    """The verifier's chain of the dead-reckoned node ``poses`` (N, 3): their consecutive steps with the motion model's
    sigmas × ``scale``."""
    p = np.asarray(poses, dtype=float)
    chain = OdometryChain(config=config or PoseGraphConfig(), sigma_scale=scale)
    for k in range(1, len(p)):
        chain.append(between(p[k - 1], p[k]))
    return chain


def _right(c: dict) -> bool:  # type: ignore[type-arg]
    return is_right(c["truth"]["error_m"], c["truth"]["error_deg"], THRESHOLDS[0])


Candidates = list[dict]  # type: ignore[type-arg]  # closure-audit candidates as the audit's JSON holds them


def verdicts(candidates: Candidates, poses: ArrayLike, *, scales: tuple[float, ...], chi2: float,
             match: RegionMatchConfig | None = None) -> Candidates:
    """One row per scale and closure set ("accepted", "held_by_ml"): how many right and wrong closures the odometry
    check and PCM at ``chi2`` refuse, and the wrong ones more than ``FAR_M`` off the truth that PCM keeps (node
    pairs). ``candidates`` are closure-audit candidates (dicts with ``ref_node``, ``cur_node``, ``pose``,
    ``accepted``, ``held_by_ml``, ``truth``)."""
    m = match or RegionMatchConfig()
    floor = np.diag([m.sigma_xy**2, m.sigma_xy**2, m.sigma_theta**2])
    edges = [c for c in candidates if c.get("proposal") != "adjacent" and c["accepted"]]
    edges.sort(key=lambda c: (max(c["ref_node"], c["cur_node"]), min(c["ref_node"], c["cur_node"])))  # arrival
    rows = []
    for scale in scales:
        chain = chain_of(poses, scale=scale)
        for name, pick in (("accepted", edges), ("held_by_ml", [c for c in edges if c["held_by_ml"]])):
            closures = [Closure(c["ref_node"], c["cur_node"], np.asarray(c["pose"], dtype=float), floor) for c in pick]
            ok = [_right(c) for c in pick]
            odo = set(odometry_refuted(chain, closures, chi2))
            pcm = set(ClosureVerifier(chi2, chain).refuted(closures))
            far = [k for k, c in enumerate(pick) if not ok[k] and c["truth"]["error_m"] > FAR_M]
            rows.append({
                "scale": scale, "set": name, "n": len(pick), "right": sum(ok), "wrong": len(pick) - sum(ok),
                "wrong_far": len(far),
                "odometry_refused_right": sum(ok[k] for k in odo),
                "odometry_refused_wrong": sum(not ok[k] for k in odo),
                "pcm_refuted_right": sum(ok[k] for k in pcm), "pcm_refuted_wrong": sum(not ok[k] for k in pcm),
                "pcm_kept_far": [[pick[k]["ref_node"], pick[k]["cur_node"]] for k in far if k not in pcm],
            })  # fmt: skip
    return rows


def readmission(candidates: Candidates, poses: ArrayLike, *, scales: tuple[float, ...], chi2: float, span: int,
                pair_nodes: int | None = None, match: RegionMatchConfig | None = None) -> Candidates:
    """One row per scale: the accepted closures replayed in arrival order, kept by PCM decided at arrival and by the
    choice per revisit (:func:`~mapping.filter.closure_readmission.readmitted`, groups of ``span`` nodes): right and
    wrong kept, right lost, and the far ones kept (node pairs); PCM over short stretches with ``pair_nodes``."""
    m = match or RegionMatchConfig()
    floor = np.diag([m.sigma_xy**2, m.sigma_xy**2, m.sigma_theta**2])
    edges = [c for c in candidates if c.get("proposal") != "adjacent" and c["accepted"]]
    edges.sort(key=lambda c: (max(c["ref_node"], c["cur_node"]), min(c["ref_node"], c["cur_node"])))  # arrival
    closures = [Closure(c["ref_node"], c["cur_node"], np.asarray(c["pose"], dtype=float), floor) for c in edges]
    ok = [_right(c) for c in edges]
    far = [not ok[k] and c["truth"]["error_m"] > FAR_M for k, c in enumerate(edges)]
    rows = []
    for scale in scales:
        chain = chain_of(poses, scale=scale)
        verifier = ClosureVerifier(chi2, chain) if pair_nodes is None else \
            LocalClosureVerifier(chi2, chain, span=pair_nodes)
        kept: list[int] = []
        for k in range(len(closures)):
            seen = [*kept, k]
            bad = set(verifier.refuted([closures[i] for i in seen]))
            kept = [seen[i] for i in range(len(seen)) if i not in bad]
        row: dict = {"scale": scale, "n": len(edges), "right": sum(ok), "wrong_far": sum(far),  # type: ignore[type-arg]
                     "groups": len(revisit_groups(closures, span))}
        for name, keep in (("at_arrival", set(kept)), ("per_revisit", set(readmitted(verifier, closures, span)))):
            row[name] = {"kept_right": sum(ok[i] for i in keep), "kept_wrong": sum(not ok[i] for i in keep),
                         "lost_right": sum(ok[i] for i in range(len(edges)) if i not in keep),
                         "kept_far": [[edges[i]["ref_node"], edges[i]["cur_node"]] for i in sorted(keep) if far[i]]}
        rows.append(row)
    return rows


def readmission_markdown(rows: list[dict]) -> str:  # type: ignore[type-arg]
    lines = ["", "Replayed in arrival order: PCM decided at arrival against the choice per revisit over every closure "
             "seen so far (closures.readmit_revisit_nodes).", "",
             "| scale | n (right, far) | revisits | at arrival: kept right / wrong, right lost | far kept "
             "| per revisit: kept right / wrong, right lost | far kept |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        cells = []
        for name in ("at_arrival", "per_revisit"):
            v = r[name]
            cells.append(f"{v['kept_right']} / {v['kept_wrong']}, {v['lost_right']}")
            cells.append(", ".join(f"{a}–{b}" for a, b in v["kept_far"]) or "none")
        head = f"| {r['scale']:g} | {r['n']} ({r['right']}, {r['wrong_far']}) | {r['groups']} | "
        lines.append(head + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def markdown(audit: dict, rows: list[dict], chi2: float) -> str:  # type: ignore[type-arg]
    lines = [
        f"# Chain tests on a closure audit's closures: {audit['log']}, seed {audit['seed']}"
        + (f" ({' '.join(audit['settings'])})" if audit["settings"] else " (defaults)"),
        "",
        f"Offline, on the run's closures (Kümmerle error of the run {audit['relations_m']} m): the odometry check and "
        f"PCM at χ² {chi2:g} against the run's chain, motion-model sigmas × scale, closures at the constraint floor. "
        f"Right = {THRESHOLDS[0][0]} m / {THRESHOLDS[0][1]:g}°; far = wrong by more than {FAR_M:g} m.",
        "",
        "| scale | closures | n | right | wrong (far) | odometry check refuses right / wrong | PCM refutes right / wrong "
        "| far ones PCM keeps |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        kept = ", ".join(f"{a}–{b}" for a, b in r["pcm_kept_far"]) or "none"
        lines.append(f"| {r['scale']:g} | {r['set']} | {r['n']} | {r['right']} | {r['wrong']} ({r['wrong_far']}) "
                     f"| {r['odometry_refused_right']} / {r['odometry_refused_wrong']} "
                     f"| {r['pcm_refuted_right']} / {r['pcm_refuted_wrong']} | {kept} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("audit", type=Path, help="a closure audit's OUT.json")
    ap.add_argument("--scales", default="3,1,0.5", help="comma-separated closures.odometry_sigma_scale values")
    ap.add_argument("--chi2", type=float, default=16.3, help="the tests' χ² bound (closures.pcm_chi2)")
    ap.add_argument("--out", type=Path, default=None, help="OUT.json / OUT.md (default AUDIT_chain_verification)")
    ap.add_argument("--readmit", type=int, default=None, help="replay with closures.readmit_revisit_nodes = SPAN")
    ap.add_argument("--pair-nodes", type=int, default=None, help="with --readmit: closures.pcm_pair_nodes = K")
    args = ap.parse_args()
    audit = json.loads(args.audit.read_text())
    scales = tuple(float(s) for s in args.scales.split(","))
    rows = verdicts(audit["candidates"], audit["node_chain"], scales=scales, chi2=args.chi2)
    out = args.out or args.audit.with_name(args.audit.stem + "_chain_verification")
    result = {"audit": str(args.audit), "chi2": args.chi2, "rows": rows}
    text = markdown(audit, rows, args.chi2)
    if args.readmit is not None:
        replay = readmission(audit["candidates"], audit["node_chain"], scales=scales, chi2=args.chi2,
                             span=args.readmit, pair_nodes=args.pair_nodes)
        result.update(readmit_revisit_nodes=args.readmit, pcm_pair_nodes=args.pair_nodes, readmission=replay)
        text += readmission_markdown(replay)
    write_results(out.with_suffix(".json"), result)
    write_results(out.with_suffix(".md"), text)
    print(text)


if __name__ == "__main__":
    main()
