"""Attempts at the CamVid route's revisits (issue 7 goal: 85 %), none adopted as a default.

(1) Temporal smoothing: each frame's D_v replaced by the mean over ±w frames along the route, so
    a frame stands for its stretch of street rather than one noisy label image.
(2) Revisit-only neighbours: a frame's k descriptor neighbours are searched only among frames
    more than E frames away in time (the temporal window still links the route), so that kNN
    edges have to go to another visit rather than to the frame's own neighbours.

Case 2 + L2 on flat-ground centroids (the best setting of benchmarks/urban/camvid.py), γ chosen by the
library's label-free sweep rule (maximum plain modularity). Part A scores every setting on the
evaluation route itself (so its best row is optimistic). Part B chooses (w, E, k) without the
held-out labels: two folds of two CamVid sequences each (the route's frames of those sequences, in
route order); the setting best on one fold is scored on the other fold and on the whole route.
The "own-sequence kNN" column is benchmarks/urban/camvid.py's ceiling diagnostic on the smoothed descriptors.

    OMP_NUM_THREADS=1 python -m benchmarks.urban.camvid_smoothing
"""

from __future__ import annotations

import argparse

import numpy as np

from benchmarks.urban.camvid import cross_half_knn, halves
from benchmarks.urban.common import fmt_pct, load_camvid_route, write_results
from mapping.config import UrbanConfig
from mapping.urban.descriptors import descriptors, smooth_along_route
from mapping.urban.evaluation import per_area_accuracy
from mapping.urban.features import route_slots
from mapping.urban.pipeline import cluster_descriptors
from mapping.urban.similarity import prepare


def score(d0: np.ndarray, truth: np.ndarray, cfg: UrbanConfig, w: int, exclude: int, k: int, algo: str) -> tuple[float, int]:
    """Mean per-area accuracy and community count of one setting (γ by the sweep), through the library's
    ``UrbanConfig(descriptor_smoothing=w, knn_exclude=E, knn=k)``."""
    run = cfg.model_copy(update={"descriptor_smoothing": w, "knn_exclude": exclude, "knn": k, "algorithm": algo})
    part, _, _ = cluster_descriptors(d0, cfg=run)
    return per_area_accuracy(truth, part.membership).mean, part.n_communities


def cross_validated(d0: np.ndarray, truth: np.ndarray, cfg: UrbanConfig, lines: list[str]) -> list[dict[str, object]]:
    """Part B: (w, E, k) chosen on two sequences (Leiden), scored on the other two and on the whole route."""
    grid = [(w, e, k) for w in (0, 8, 15, 30) for e in (0, 40, 100) for k in (15, 30, 60)]
    areas = np.unique(truth)
    halves_of_areas = [areas[: len(areas) // 2], areas[len(areas) // 2 :]]
    lines += ["## B. (w, E, k) chosen on two sequences, scored on the other two and on the whole route", "",
              "| tuned on areas | chosen w, E, k | score there | held-out areas | algorithm | held-out | whole route |",
              "|---|---|---|---|---|---|---|"]  # fmt: skip
    out: list[dict[str, object]] = []
    for tune, test in (halves_of_areas, halves_of_areas[::-1]):
        it, ih = np.flatnonzero(np.isin(truth, tune)), np.flatnonzero(np.isin(truth, test))
        scores = {s: score(d0[it], truth[it], cfg, *s, "leiden")[0] for s in grid}
        chosen = max(grid, key=lambda s: scores[s])  # ties: the first (smallest) setting of the grid
        for algo in ("leiden", "louvain"):
            held, _ = score(d0[ih], truth[ih], cfg, *chosen, algo)
            whole, n_comm = score(d0, truth, cfg, *chosen, algo)
            out.append({"tuned_on": tune.tolist(), "chosen": chosen, "tuning_score": scores[chosen],
                        "held_out": test.tolist(), "algorithm": algo, "held_out_score": held, "whole_route": whole,
                        "whole_route_communities": n_comm})  # fmt: skip
            lines.append(f"| {tune.tolist()} | {chosen} | {fmt_pct(scores[chosen])} | {test.tolist()} | {algo} | "
                         f"{fmt_pct(held)} | {fmt_pct(whole)} ({n_comm} communities) |")  # fmt: skip
            print(lines[-1], flush=True)
    lines.append("")
    return out


def main() -> None:
    loaded = load_camvid_route()
    if loaded is None:
        return
    route, truth = loaded
    half = halves(truth)
    # The paper's sweep rule on the plain graph (the defaults when these results were taken; with today's
    # defaults, α = 4 and the revisit rule, see benchmarks/urban/camvid_temporal.py, smoothing lowers the score: 73.8 %).
    cfg = UrbanConfig(monocular="flat_ground", resolution_rule="modularity")
    d0 = descriptors(route_slots(route, cfg=cfg), case="case2")
    rows: list[dict[str, object]] = []
    lines = ["# CamVid route: temporal smoothing and revisit-only neighbours (Case 2, L2, flat ground)", "",
             f"{len(truth)} frames, 4 areas, halves interleaved; γ by the sweep (max plain modularity).", "",
             "## A. Every setting on the evaluation route itself (k = 15 neighbours; optimistic)", "",
             "| smoothing ±w | kNN excludes ±E | own-sequence kNN | algorithm | communities | mean per-area |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for w in (0, 3, 8, 15):
        ceiling = cross_half_knn(prepare(smooth_along_route(d0, w), "l2"), truth, half)
        for exclude in (0, 40, 100):
            for algo in ("leiden", "louvain"):
                acc, n_comm = score(d0, truth, cfg, w, exclude, cfg.knn, algo)
                rows.append({"window": w, "exclude": exclude, "own_sequence_knn": ceiling, "algorithm": algo,
                             "n_communities": n_comm, "mean": acc})  # fmt: skip
                lines.append(f"| {w} | {exclude} | {fmt_pct(ceiling)} | {algo} | {n_comm} | {fmt_pct(acc)} |")
                print(lines[-1], flush=True)
    best = max(rows, key=lambda r: float(r["mean"]))  # type: ignore[arg-type]
    base = [r for r in rows if r["window"] == 0 and r["exclude"] == 0]
    lines += ["", f"Without either (first rows): {', '.join(fmt_pct(float(r['mean'])) for r in base)}; best row "  # type: ignore[arg-type]
              f"{fmt_pct(float(best['mean']))} (w = {best['window']}, E = {best['exclude']}, {best['algorithm']}).", ""]  # type: ignore[arg-type]  # fmt: skip
    folds = cross_validated(d0, truth, cfg, lines)
    write_results("urban_camvid_smoothing", {"rows": rows, "folds": folds, "frames": len(truth)}, "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    # No options: --help prints what the benchmark does and writes.
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
