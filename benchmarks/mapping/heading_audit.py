"""Does a heading bound that grows with the path separate right loop closures from wrong ones? (issue 18)

    python -m benchmarks.mapping.heading_audit AUDIT.json [AUDIT.json ...] [--sigma0 1] [--sigmas 3]
        [--drift 0.25,0.5,1,1.5,2,3.2] [--out benchmarks/results/closure_heading_audit]

Reads closure audits (:mod:`benchmarks.mapping.closure_audit`, which records for every converged candidate its heading
disagreement with the registered odometry chain, ``odometry_disagreement_deg``, and the chain's path between the two
nodes, ``path_m``) and, for the bound of :func:`mapping.filter.heading_check.heading_bound_deg` at each drift ``k``
(degrees per √m), counts the right and wrong closures it would refuse; and per audit the largest ``k`` no right
closure needs more than (the smallest that keeps every right one). Right = 0.3 m / 3° of the corrected log's relative
pose, wrong = beyond 1 m / 10° (the audit's thresholds). Writes OUT.json and OUT.md.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from benchmarks.provenance import write_results
from mapping.filter.heading_check import heading_bound_deg

ROOT = Path(__file__).resolve().parents[2]


def converged(path: Path) -> list[dict]:  # type: ignore[type-arg]
    """The audit's converged edge candidates: path, heading disagreement, right / near / ML flags."""
    d = json.loads(path.read_text())
    out = []
    for c in d["candidates"]:
        if c["proposal"] != "edge" or not c["converged"]:
            continue
        t, s = c["truth"], c["scores"]
        out.append({"path_m": s["path_m"], "deg": s["odometry_disagreement_deg"], "ml": c["held_by_ml"],
                    "right": t["error_m"] <= 0.3 and t["error_deg"] <= 3.0,
                    "wrong": not (t["error_m"] <= 1.0 and t["error_deg"] <= 10.0)})  # fmt: skip
    return out


def needed_drift(cands: list[dict], *, sigma0: float, sigmas: float) -> float:  # type: ignore[type-arg]
    """The smallest drift (deg/√m) whose bound keeps every right closure."""
    return max((max(0.0, (c["deg"] / sigmas - sigma0) / math.sqrt(max(c["path_m"], 1e-9)))
                for c in cands if c["right"]), default=0.0)  # fmt: skip


def counts(cands: list[dict], *, sigma0: float, drift: float, sigmas: float) -> dict[str, object]:  # type: ignore[type-arg]
    """Right and wrong closures (all, and those the ML particle held) the bound at ``drift`` refuses."""

    def refused(c: dict) -> bool:  # type: ignore[type-arg]
        bound = heading_bound_deg(c["path_m"], sigma0_deg=sigma0, drift_deg_per_sqrt_m=drift, sigmas=sigmas)
        return bool(c["deg"] > bound)

    row: dict[str, object] = {"drift": drift}
    for kind in ("right", "wrong"):
        sel = [c for c in cands if c[kind]]
        ml = [c for c in sel if c["ml"]]
        row[kind] = f"{sum(map(refused, sel))} / {len(sel)}"
        row[f"{kind}_ml"] = f"{sum(map(refused, ml))} / {len(ml)}"
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("audits", nargs="+", type=Path)
    ap.add_argument("--sigma0", type=float, default=1.0)
    ap.add_argument("--sigmas", type=float, default=3.0)
    ap.add_argument("--drift", default="0.25,0.5,1,1.5,2,3.2")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "closure_heading_audit")
    args = ap.parse_args()
    drifts = [float(v) for v in args.drift.split(",")]
    lines = [f"# Heading bound against the registered chain: n · (σ0 + k·√path), σ0 = {args.sigma0}°, "
             f"n = {args.sigmas}", "",
             "Refused by the bound: right (0.3 m / 3°) and wrong (beyond 1 m / 10°) converged closures, all and held "
             "by the ML particle at the end of the audited run.", ""]  # fmt: skip
    audits: dict[str, object] = {}
    summary: dict[str, object] = {"sigma0_deg": args.sigma0, "sigmas": args.sigmas, "audits": audits}
    for path in args.audits:
        cands = converged(path)
        need = needed_drift(cands, sigma0=args.sigma0, sigmas=args.sigmas)
        rows = [counts(cands, sigma0=args.sigma0, drift=k, sigmas=args.sigmas) for k in drifts]
        right_max = max((c["deg"] for c in cands if c["right"]), default=None)
        wrong_min = min((c["deg"] for c in cands if c["wrong"]), default=None)
        n_right, n_wrong = sum(c["right"] for c in cands), sum(c["wrong"] for c in cands)
        audits[path.stem] = {"needed_drift": round(need, 3), "rows": rows, "right_max_deg": right_max,
                             "wrong_min_deg": wrong_min}  # fmt: skip
        lines += [f"## {path.stem}", "",
                  f"Right closures: {n_right}, heading disagreement up to {right_max}°; wrong: {n_wrong}, from "
                  f"{wrong_min}°. Smallest k keeping every right closure: {need:.3f} °/√m.", "",
                  "| k (°/√m) | right refused | right ML refused | wrong refused | wrong ML refused |",
                  "|---|---|---|---|---|"]
        lines += [f"| {r['drift']:g} | {r['right']} | {r['right_ml']} | {r['wrong']} | {r['wrong_ml']} |" for r in rows]
        lines.append("")
    text = "\n".join(lines)
    write_results(args.out.with_suffix(".json"), summary)
    write_results(args.out.with_suffix(".md"), text + "\n")
    print(text)


if __name__ == "__main__":
    main()
