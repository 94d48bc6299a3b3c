"""Route contiguity vs appearance on the CamVid route: the temporal-edge weight and the revisit rule.

The kNN graph's temporal-window edges weigh ``temporal_weight`` (α) × their similarity, and the γ sweep keeps
either the partition of maximum plain modularity (the paper's rule) or of maximum modularity on the edges
beyond the window only (``resolution_rule="revisit_modularity"``). Case 2 + L2 on flat-ground centroids and
Case 1 (no metric at all), no smoothing, default k = 15 and window = 8.

A. Every α × rule on the whole route (optimistic: this is where the idea was found), with the synthetic
   drives of benchmarks/urban/accuracy.py at the same settings (they must stay ≥ 90 %).
B. α chosen without the held-out labels: on two CamVid sequences (their frames in route order, Leiden,
   revisit rule), scored on the other two and on the whole route, both ways (as benchmarks/urban/camvid_smoothing.py).

    OMP_NUM_THREADS=1 python -m benchmarks.urban.camvid_temporal
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.urban.common import fmt_pct, load_camvid_route, write_results
from mapping.config import UrbanConfig
from mapping.urban.descriptors import descriptors
from mapping.urban.evaluation import per_area_accuracy
from mapping.urban.features import route_slots
from mapping.urban.pipeline import cluster_descriptors
from mapping.urban.route import read_route

ALPHAS = (1.0, 2.0, 3.0, 4.0, 6.0, 8.0)
RULES = ("modularity", "revisit_modularity")
SYNTHETIC = [Path(tempfile.gettempdir()) / f"semmap_urban_bench/s{s}_f1500_a5_480x360" for s in (0, 1, 2)]


def score(desc: np.ndarray, truth: np.ndarray, cfg: UrbanConfig) -> tuple[float, int, float]:
    part, _, _ = cluster_descriptors(desc, cfg=cfg)
    return per_area_accuracy(truth, part.membership).mean, part.n_communities, part.resolution


def synthetic_drives() -> list[tuple[np.ndarray, np.ndarray]]:
    """(truth, Case 2 D_v) of the cached benchmarks/urban/accuracy.py drives (run it once to create them)."""
    out = []
    for root in SYNTHETIC:
        if (root / "route.json").is_file():
            route = read_route(root)
            truth = np.array([route.truth[n] for n in route.names])  # type: ignore[index]
            out.append((truth, descriptors(route_slots(route, cfg=UrbanConfig()), case="case2")))
    return out


def main() -> None:
    loaded = load_camvid_route()
    if loaded is None:
        return
    route, truth = loaded
    fg = UrbanConfig(monocular="flat_ground")
    ip = UrbanConfig(monocular="image_plane")
    d_fg = descriptors(route_slots(route, cfg=fg), case="case2")
    d_c1 = descriptors(route_slots(route, cfg=ip), case="case1")
    syn = synthetic_drives()
    lines = ["# CamVid route: temporal-edge weight α and the revisit rule (no smoothing, k = 15, window = 8)", "",
             f"{len(truth)} frames, 4 areas, halves interleaved. Synthetic: {len(syn)} drives of benchmarks/urban/accuracy.py "
             "(Case 2, L2, Leiden).", "",
             "## A. Every α × rule on the whole route (optimistic: the idea was found here)", "",
             "| α | γ rule | Case 2 flat ground, Leiden | Louvain | Case 1, Leiden | Louvain | synthetic (per drive) |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    rows: list[dict[str, object]] = []
    for alpha in ALPHAS:
        for rule in RULES:
            row: dict[str, object] = {"temporal_weight": alpha, "resolution_rule": rule}
            cells = []
            for name, desc, base in (("case2_flat_ground", d_fg, fg), ("case1", d_c1, ip)):
                for algo in ("leiden", "louvain"):
                    cfg = base.model_copy(update={"descriptor": name[:5], "temporal_weight": alpha,
                                                  "resolution_rule": rule, "algorithm": algo})  # fmt: skip
                    acc, n_comm, gamma = score(desc, truth, cfg)
                    row[f"{name}_{algo}"] = {"mean": acc, "n_communities": n_comm, "resolution": gamma}
                    cells.append(f"{fmt_pct(acc)} ({n_comm}, γ {gamma})")
            cfg = UrbanConfig(temporal_weight=alpha, resolution_rule=rule)
            row["synthetic"] = [score(d, t, cfg)[0] for t, d in syn]
            rows.append(row)
            lines.append(f"| {alpha} | {rule} | " + " | ".join(cells) + " | "
                         + " / ".join(fmt_pct(v) for v in row["synthetic"]) + " |")  # type: ignore[union-attr]  # fmt: skip
            print(lines[-1], flush=True)
    lines += ["", "## B. α chosen on two sequences (Case 2 flat ground, Leiden, revisit rule), scored on the other two",
              "", "| tuned on areas | score there per α | chosen α | held-out areas | held-out Leiden | Louvain "
              "| whole route Leiden | Louvain |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    folds: list[dict[str, object]] = []
    areas = np.unique(truth)
    pair = [areas[: len(areas) // 2], areas[len(areas) // 2 :]]
    for tune, test in (pair, pair[::-1]):
        it, ih = np.flatnonzero(np.isin(truth, tune)), np.flatnonzero(np.isin(truth, test))
        base = fg.model_copy(update={"resolution_rule": "revisit_modularity"})
        tuned = {a: score(d_fg[it], truth[it], base.model_copy(update={"temporal_weight": a}))[0] for a in ALPHAS}
        chosen = max(ALPHAS, key=lambda a: tuned[a])  # ties: the smallest α
        res = {}
        for algo in ("leiden", "louvain"):
            cfg = base.model_copy(update={"temporal_weight": chosen, "algorithm": algo})
            res[algo] = (score(d_fg[ih], truth[ih], cfg)[0], score(d_fg, truth, cfg)[0])
        folds.append({"tuned_on": tune.tolist(), "tuning_scores": tuned, "chosen": chosen, "held_out": test.tolist(),
                      "held_out_score": {a: r[0] for a, r in res.items()},
                      "whole_route": {a: r[1] for a, r in res.items()}})  # fmt: skip
        per = ", ".join(f"{a:g}: {fmt_pct(v)}" for a, v in tuned.items())
        lines.append(f"| {tune.tolist()} | {per} | {chosen} | {test.tolist()} | {fmt_pct(res['leiden'][0])} | "
                     f"{fmt_pct(res['louvain'][0])} | {fmt_pct(res['leiden'][1])} | {fmt_pct(res['louvain'][1])} |")  # fmt: skip
        print(lines[-1], flush=True)
    lines.append("")
    write_results("urban_camvid_temporal", {"rows": rows, "folds": folds, "frames": len(truth)}, "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    # No options: --help prints what the benchmark does and writes.
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
