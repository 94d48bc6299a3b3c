"""Speed of the urban pipeline on 2 cores.

(a) a 1,500-frame synthetic route from label + disparity PNGs to communities (goal ≤ 10 s);
(b) the paper's dense graph vs the sparse kNN graph at 1.5k frames, side by side (accuracy, time);
(c) clustering 10k and 100k-frame descriptor sets with the sparse graph (goal ≤ 60 s at 100k).
The large sets are long drives re-assembled from the route's per-frame entity slots: random
stretches of 100-200 frames of a random area, centroids jittered by 0.3 m and 5 % of entities dropped.

    OMP_NUM_THREADS=1 python -m benchmarks.urban.speed [--quick] [--repeats 3]   # quick: (a) once, (b), 10k

The machine is shared: wall times are inflated by other jobs (load average recorded). The "CPU s"
column of the 1-worker row is the extraction's own CPU time, which contention inflates much less;
on 2 idle cores the 2-worker wall time is about half of it plus the clustering.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from benchmarks.urban.accuracy import get_route
from benchmarks.urban.common import fmt_pct, write_results
from mapping.config import UrbanConfig
from mapping.urban.descriptors import SlotFeatures, descriptors
from mapping.urban.evaluation import per_area_accuracy
from mapping.urban.features import route_slots
from mapping.urban.pipeline import cluster_descriptors, run_communities
from mapping.urban.route import read_route


def long_drive(slots: SlotFeatures, truth: np.ndarray, n: int, rng: np.random.Generator) -> tuple[SlotFeatures, np.ndarray]:
    by_area = {a: np.nonzero(truth == a)[0] for a in np.unique(truth)}
    idx: list[np.ndarray] = []
    lab: list[np.ndarray] = []
    total = 0
    prev = -1
    while total < n:
        a = int(rng.choice([x for x in by_area if x != prev]))
        prev = a
        frames = by_area[a]
        length = int(rng.integers(100, 201))
        start = int(rng.integers(0, max(1, len(frames) - length)))
        pick = frames[start : start + length]
        idx.append(pick)
        lab.append(np.full(len(pick), a))
        total += len(pick)
    sel = np.concatenate(idx)[:n]
    presence = slots.presence[sel] & (rng.random(slots.presence[sel].shape) > 0.05)
    points = slots.points[sel] + rng.normal(0.0, 0.3, slots.points[sel].shape).astype(np.float32)
    return SlotFeatures(presence, slots.side[sel] * presence, points), np.concatenate(lab)[:n]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--large-only", action="store_true", help="only (c); writes urban_speed_large.*")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each (a) setting (min and median reported)")
    args = ap.parse_args()
    root, miou = get_route(0, 1500, 5, 480, 360)
    route = read_route(root)
    truth = np.array([route.truth[n] for n in route.names])  # type: ignore[index]
    out: dict[str, object] = {"cpu_count": os.cpu_count(), "load_average_at_start": os.getloadavg()}
    lines = ["# Urban pipeline speed (2 cores; the machine is shared, see load average)", "",
             f"Load average at start: {', '.join(f'{x:.1f}' for x in os.getloadavg())}.", ""]  # fmt: skip
    slots = route_slots(route, cfg=UrbanConfig())
    if args.large_only:
        large(args, slots, truth, out, lines)
        return
    # (a) end to end
    repeats = 1 if args.quick else args.repeats
    lines += ["## (a) 1,500-frame route, label images to communities", "",
              f"Each setting run {repeats}× in turn; total s = min / median over the runs (contention only adds time,",
              "so the minimum is the closest to an idle machine); the stage columns are the fastest run's.", "",
              "| setting | frames | total s (min / median) | read | features | cluster | CPU s (main process) | mean per-area |",
              "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    a_rows = []
    settings = [("sweep (default)", UrbanConfig()), ("γ = 1, 5 seeds", UrbanConfig(resolution=1.0)),
                ("γ = 1, 1 worker", UrbanConfig(resolution=1.0, workers=1)),
                ("γ = 1, full resolution (stride 1)", UrbanConfig(resolution=1.0, pixel_stride=1))]  # fmt: skip
    runs: dict[str, list[tuple[float, float, object]]] = {label: [] for label, _ in settings}
    for _ in range(repeats):
        for label, cfg in settings:
            t, cpu = time.perf_counter(), time.process_time()
            res = run_communities(root, settings=cfg)
            runs[label].append((time.perf_counter() - t, time.process_time() - cpu, res))
    for label, _ in settings:
        walls = [w for w, _, _ in runs[label]]
        total, cpu, res = min(runs[label], key=lambda r: r[0])
        ev = res.evaluation or {}  # type: ignore[attr-defined]
        a_rows.append({"setting": label, "seconds": total, "seconds_all": walls, "seconds_median": float(np.median(walls)),
                       "cpu_seconds": cpu, "timings": res.timings, "mean": ev.get("mean_per_area")})  # type: ignore[attr-defined]  # fmt: skip
        tm = res.timings  # type: ignore[attr-defined]
        lines.append(f"| {label} | {len(res.communities)} | {total:.1f} / {np.median(walls):.1f} | {tm['read']:.2f} | "  # type: ignore[attr-defined]
                     f"{tm['features']:.1f} | {tm['cluster']:.2f} | {cpu:.1f} | {fmt_pct(ev.get('mean_per_area'))} |")  # type: ignore[arg-type]  # fmt: skip
        print(lines[-1], flush=True)
    out["end_to_end"] = a_rows
    # (b) dense vs sparse
    desc = descriptors(slots, case="case2")
    lines += ["", "## (b) dense M (paper) vs sparse kNN graph, 1.5k frames, Case 2 + L2, Leiden", "",
              "| graph | γ | edges | seconds (graph + 5 seed runs) | communities | mean per-area |", "|---|---|---|---|---|---|"]  # fmt: skip
    b_rows = []
    for kind in ("dense", "knn"):
        for gamma in (1.0, None):
            if kind == "dense" and gamma is None and args.quick:
                continue
            cfg = UrbanConfig(graph=kind, resolution=gamma)  # type: ignore[arg-type]
            t = time.perf_counter()
            part, _, graph = cluster_descriptors(desc, cfg=cfg)
            sec = time.perf_counter() - t
            acc = per_area_accuracy(truth, part.membership)
            b_rows.append({"graph": kind, "resolution": part.resolution, "swept": gamma is None, "edges": len(graph.weights),
                           "seconds": sec, "n_communities": part.n_communities, "mean": acc.mean})  # fmt: skip
            lines.append(f"| {kind} | {part.resolution} ({'sweep' if gamma is None else 'fixed'}) | {len(graph.weights):,} | "
                         f"{sec:.2f} | {part.n_communities} | {fmt_pct(acc.mean)} |")  # fmt: skip
            print(lines[-1], flush=True)
    out["dense_vs_sparse"] = b_rows
    large(args, slots, truth, out, lines)


def large(args: argparse.Namespace, slots: SlotFeatures, truth: np.ndarray, out: dict[str, object],
          lines: list[str]) -> None:  # fmt: skip
    # (c) large descriptor sets
    lines += ["", "## (c) large descriptor sets, sparse graph (kNN via keyframes above 20k), Case 2 + L2, Leiden", "",
              "| frames | graph s (CPU s) | edges | γ | cluster s (1 seed, CPU s) | graph + cluster s | communities | Q(γ=1) "
              "| mean per-area |", "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    c_rows = []
    from mapping.urban.communities import best_partition, modularity
    from mapping.urban.similarity import prepare
    from mapping.urban.similarity_graph import knn_graph

    for n in (10_000,) if args.quick else (10_000, 100_000):
        big, big_truth = long_drive(slots, truth, n, np.random.default_rng(1))
        d = descriptors(big, case="case2")
        cfg = UrbanConfig()
        t, cpu = time.perf_counter(), time.process_time()
        graph = knn_graph(prepare(d, "l2"), "l2", k=cfg.knn, window=cfg.temporal_window,
                          exact_max=cfg.exact_knn_max_frames, seed=0)  # fmt: skip
        t_graph, cpu_graph = time.perf_counter() - t, time.process_time() - cpu
        g = graph.to_igraph()
        for gamma in (1.0, 0.5, 0.25):
            t, cpu = time.perf_counter(), time.process_time()
            part = best_partition(g, algorithm="leiden", implementation="igraph", resolution=gamma, n_seeds=1)
            t_cl, cpu_cl = time.perf_counter() - t, time.process_time() - cpu
            acc = per_area_accuracy(big_truth, part.membership)
            q1 = modularity(g, part.membership)
            c_rows.append({"frames": n, "graph_seconds": t_graph, "resolution": gamma, "cluster_seconds": t_cl,
                           "edges": len(graph.weights), "n_communities": part.n_communities, "q1": q1,
                           "cpu_graph": cpu_graph, "cpu_cluster": cpu_cl,
                           "mean": acc.mean})  # fmt: skip
            lines.append(f"| {n:,} | {t_graph:.1f} ({cpu_graph:.1f}) | {len(graph.weights):,} | {gamma} | "
                         f"{t_cl:.1f} ({cpu_cl:.1f}) | "
                         f"{t_graph + t_cl:.1f} | {part.n_communities} | {q1:.3f} | {fmt_pct(acc.mean)} |")  # fmt: skip
            print(lines[-1], flush=True)
    out["large"] = c_rows
    out["load_average_at_end"] = os.getloadavg()
    lines += ["", f"Load average at end: {', '.join(f'{x:.1f}' for x in os.getloadavg())}.", ""]
    name = "urban_speed_large" if args.large_only else "urban_speed_quick" if args.quick else "urban_speed"
    write_results(name, out, "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
