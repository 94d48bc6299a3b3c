"""Two or more room_diagnostics runs of the same tours side by side: every seed, the mean and the worst building.

    python -m benchmarks.mapping.room_compare NAME=A.json[,A2.json] NAME=B.json ... --out benchmarks/results/NAME

Each input is one or more (comma-separated) ``benchmarks.mapping.room_diagnostics`` results; rows are matched by (tour, seed). Per tour and seed:
segmentation Jaccard, S_c / ceiling and topological error of each run; then per run the mean over all rows, the
per-building means and the worst building (lowest mean Jaccard over its seeds). Extra ``REF=radish_segmentation.json``
inputs are read as ``benchmarks.mapping.radish_segmentation`` rows (real tours only).
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.provenance import read_results, write_results


def load(path: Path) -> dict[tuple[str, int], dict[str, float]]:
    """(tour, seed) → Jaccard, S_c / ceiling, topological error, regions (either result format)."""
    out: dict[tuple[str, int], dict[str, float]] = {}
    for r in read_results(path):
        if "tour" in r:
            key, m, ceil = (r["tour"], int(r["seed"])), r, r["ceiling_S_c"]
        else:
            if r.get("kind") != "real":
                continue
            key, m, ceil = (f"real:{r['log']}", int(r["seed"])), r["method"], r["ceiling_S_c"]
        out[key] = {"jaccard": m["jaccard"], "S_c_ratio": m["S_c"] / max(ceil, 1e-9),
                    "topological_error": m["topological_error"], "regions": m["regions"]}
    return out


def summary(rows: dict[tuple[str, int], dict[str, float]], keys: list[tuple[str, int]]) -> dict[str, object]:
    by_building: dict[str, list[float]] = defaultdict(list)
    for k in keys:
        by_building[k[0]].append(rows[k]["jaccard"])
    means = {b: float(np.mean(v)) for b, v in by_building.items()}
    worst = min(means, key=means.__getitem__)
    return {
        "jaccard_mean": float(np.mean([rows[k]["jaccard"] for k in keys])),
        "S_c_ratio_mean": float(np.mean([rows[k]["S_c_ratio"] for k in keys])),
        "topological_error_mean": float(np.mean([rows[k]["topological_error"] for k in keys])),
        "topological_error_worst": float(max(rows[k]["topological_error"] for k in keys)),
        "jaccard_by_building": means, "worst_building": worst, "worst_building_jaccard": means[worst],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="NAME=PATH")
    ap.add_argument("--title", default="Room segmentation: runs compared")
    ap.add_argument("--note", default="", help="a paragraph under the title (what the runs are)")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    runs = {n: {k: v for f in p.split(",") for k, v in load(Path(f)).items()}
            for n, p in (r.split("=", 1) for r in args.runs)}
    names = list(runs)
    keys = sorted(set.intersection(*(set(r) for r in runs.values())))
    if not keys:
        raise SystemExit("no (tour, seed) in common")
    head = " | ".join(f"{n}: Jaccard % / S_c÷ceil / topo err %" for n in names)
    lines = [f"# {args.title}", "", *([args.note, ""] if args.note else []), f"| tour | seed | {head} |", "|---|---|" + "---|" * len(names)]
    for k in keys:
        cells = " | ".join(f"{100 * runs[n][k]['jaccard']:.1f} / {runs[n][k]['S_c_ratio']:.2f} / "
                           f"{100 * runs[n][k]['topological_error']:.1f}" for n in names)
        lines.append(f"| {k[0]} | {k[1]} | {cells} |")
    sums = {n: summary(runs[n], keys) for n in names}
    lines += ["", "| run | Jaccard % mean | S_c÷ceiling mean | topo err % mean / worst | worst building (mean Jaccard %) "
              "| Jaccard % by building |", "|---|---|---|---|---|---|"]
    for n, s in sums.items():
        per = ", ".join(f"{b} {100 * v:.1f}" for b, v in s["jaccard_by_building"].items())  # type: ignore[union-attr]
        lines.append(f"| {n} | {100 * s['jaccard_mean']:.1f} | {s['S_c_ratio_mean']:.2f} | "  # type: ignore[operator]
                     f"{100 * s['topological_error_mean']:.1f} / {100 * s['topological_error_worst']:.1f} | "  # type: ignore[operator]
                     f"{s['worst_building']} ({100 * s['worst_building_jaccard']:.1f}) | {per} |")  # type: ignore[operator]
    payload = {"runs": {n: p for n, p in (r.split("=", 1) for r in args.runs)}, "summary": sums,
               "rows": [{"tour": k[0], "seed": k[1], **{n: runs[n][k] for n in names}} for k in keys]}
    write_results(args.out.with_suffix(".json"), payload)
    write_results(args.out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
