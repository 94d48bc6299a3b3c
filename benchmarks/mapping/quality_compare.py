"""Means and medians of ``benchmarks.mapping.quality`` result files side by side (the method's ML particle).

    python -m benchmarks.mapping.quality_compare benchmarks/results/mapping_quality.json \\
        benchmarks/results/mapping_quality_finish_edges.json --out benchmarks/results/mapping_quality_finish_compare.md

Each file is one configuration over the same (floor, seed) tours; only tours present in every file are scored.
S_c/ceiling is per tour, then averaged. Prints (and with --out writes) a Markdown table.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from benchmarks.provenance import read_results, write_results


def stats(rows: list[dict], keys: set[tuple[str, int]]) -> tuple[dict[str, tuple[float, float]], int]:  # type: ignore[type-arg]
    """(mean, median) per column over the tours in ``keys``, and how many of them have a topological error > 3 %."""
    rows = [r for r in rows if (r["floor"], r["seed"]) in keys]
    cols = {
        "S_c/ceiling": [r["method"]["S_c"] / r["ceiling_S_c"] for r in rows],
        "topo err %": [100 * r["method"]["topological_error"] for r in rows],
        "Jaccard": [r["method"]["jaccard"] for r in rows],
        "ms/node": [r["method"]["ms_per_node"] for r in rows],
    }
    over = sum(r["method"]["topological_error"] > 0.03 for r in rows)
    return {k: (float(np.mean(v)), float(np.median(v))) for k, v in cols.items()}, over


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("files", nargs="+")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    data = {f: read_results(Path(f)) for f in args.files}
    keys = set.intersection(*({(r["floor"], r["seed"]) for r in rows} for rows in data.values()))
    lines = [
        f"# Mapping quality, mean / median over {len(keys)} tours (ML particle)",
        "",
        "| file | S_c/ceiling | topo err % | Jaccard | ms/node | tours with topo err > 3 % |",
        "|---|---|---|---|---|---|",
    ]
    for f, rows in data.items():
        s, n_bad = stats(rows, keys)
        cells = [f"{m:.3f} / {d:.3f}" if k != "ms/node" else f"{m:.1f} / {d:.1f}" for k, (m, d) in s.items()]
        lines.append(f"| {Path(f).name} | " + " | ".join(cells) + f" | {n_bad} |")
    text = "\n".join(lines) + "\n"
    if args.out:
        write_results(Path(args.out), text)
    print(text, end="")


if __name__ == "__main__":
    main()
