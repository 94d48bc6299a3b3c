"""Per-area accuracy (Urban-paper Tables 1-2) on synthetic drives: Cases 1-4 × L2/SAD/Jaccard ×
Leiden/Louvain, the SIFT/ORB bag-of-words baselines and the consecutive-chunking floor.

    python -m benchmarks.urban.accuracy            # 3 seeds × 1,500 frames (~15 min on 2 cores)
    python -m benchmarks.urban.accuracy --quick    # 1 seed × 600 frames, a few rows (~2 min)

Writes benchmarks/results/urban_accuracy{,_quick}.{json,md}. Routes are cached under $TMPDIR.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.urban.common import fmt_pct, write_results
from mapping.config import UrbanConfig
from mapping.urban.baselines import FeatureUnavailable, bow_descriptors
from mapping.urban.descriptors import descriptors
from mapping.urban.evaluation import chunking_floor, per_area_accuracy
from mapping.urban.features import route_slots
from mapping.urban.pipeline import cluster_descriptors
from mapping.urban.route import read_route
from mapping.urban.synthetic_route import simulate_route


def get_route(seed: int, frames: int, areas: int, width: int, height: int) -> tuple[Path, float]:
    root = Path(tempfile.gettempdir()) / f"semmap_urban_bench/s{seed}_f{frames}_a{areas}_{width}x{height}"
    meta = root / "route.json"
    if not meta.is_file():
        simulate_route(root, rng=np.random.default_rng(seed), n_frames=frames, n_areas=areas, width=width,
                       height=height, rgb=True)  # fmt: skip
    return root, float(json.loads(meta.read_text())["miou"])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    if args.quick:
        seeds, frames, w, h = [0], 600, 320, 240
        cases, sims, algos, feats = ["case1", "case2"], ["l2", "sad"], ["leiden", "louvain"], ["orb"]
    else:
        seeds, frames, w, h = [0, 1, 2], 1500, 480, 360
        cases, sims, algos = ["case1", "case2", "case3", "case4"], ["l2", "sad", "jaccard"], ["leiden", "louvain"]
        feats = ["sift", "orb", "surf"]
    areas = 5
    rows: dict[str, list[dict[str, object]]] = {}
    notes: list[str] = []
    mious = []
    for seed in seeds:
        root, miou = get_route(seed, frames, areas, w, h)
        mious.append(miou)
        route = read_route(root)
        truth = [route.truth[n] for n in route.names]  # type: ignore[index]
        t0 = time.perf_counter()
        slots = route_slots(route, cfg=UrbanConfig())
        t_feat = time.perf_counter() - t0

        def record(key: str, desc: np.ndarray, cfg: UrbanConfig, extra: float = 0.0) -> None:
            t = time.perf_counter()
            part, _, _ = cluster_descriptors(desc, cfg=cfg)
            acc = per_area_accuracy(truth, part.membership)
            rows.setdefault(key, []).append({
                "seed": seed, "mean": acc.mean, "per_area": acc.per_area, "n_communities": part.n_communities,
                "resolution": part.resolution, "modularity": part.modularity,
                "seconds": time.perf_counter() - t + extra,
            })  # fmt: skip
            print(f"seed {seed} {key:32s} {100 * acc.mean:5.1f}%  {part.n_communities} comms  γ={part.resolution}",
                  flush=True)  # fmt: skip

        for case in cases:
            desc = descriptors(slots, case=case)  # type: ignore[arg-type]
            for sim in sims:
                for algo in algos:
                    record(f"{case} {sim} {algo}", desc, UrbanConfig(descriptor=case, similarity=sim, algorithm=algo),
                           t_feat)  # fmt: skip
        desc2 = descriptors(slots, case="case2")
        record("case2 l2 leiden γ=1 (no sweep)", desc2, UrbanConfig(resolution=1.0), t_feat)
        record("case2 l2 leiden, paper's sweep rule (plain Q, α = 1)", desc2, UrbanConfig(resolution_rule="modularity"),
               t_feat)  # fmt: skip
        imgs = [f.left for f in route.frames]
        for feat in feats:
            try:
                t = time.perf_counter()
                bow = bow_descriptors(imgs, feature=feat, n_words=200, n_features=500,  # type: ignore[arg-type]
                                      seed=seed)  # fmt: skip
                t_bow = time.perf_counter() - t
            except FeatureUnavailable as exc:
                if str(exc) not in notes:
                    notes.append(str(exc))
                continue
            for algo in algos:
                record(f"{feat.upper()} BoW l2 {algo}", bow, UrbanConfig(similarity="l2", algorithm=algo), t_bow)
        for n_chunks in (areas, 2 * areas):
            acc = chunking_floor(truth, n_chunks)
            rows.setdefault(f"floor: {n_chunks} consecutive chunks", []).append(
                {"seed": seed, "mean": acc.mean, "per_area": acc.per_area, "n_communities": n_chunks}
            )
    lines = [
        f"# Urban per-area accuracy on synthetic drives ({'quick' if args.quick else 'full'})",
        "",
        f"{len(seeds)} seed(s) × {frames}+ frames, {areas} areas each visited twice, {w}×{h}, label mIoU "
        f"{', '.join(f'{m:.3f}' for m in mious)}. Per-area accuracy = % of an area's frames in its "
        "Hungarian-matched community (paper Tables 1-2); γ by the sweep unless stated: route edges weigh α = 4 × their "
        "similarity and the kept partition has the highest modularity on the edges beyond the temporal window "
        "(the revisit rule, docs/urban.md; persistence as tie-break).",
        "",
        "| setting | mean per-area (± sd over seeds) | worst area | communities | γ |",
        "|---|---|---|---|---|",
    ]
    for key, rs in rows.items():
        means = [float(r["mean"]) for r in rs]  # type: ignore[arg-type]
        worst = min(min(r["per_area"].values()) for r in rs)  # type: ignore[union-attr]
        comms = "/".join(str(r["n_communities"]) for r in rs)
        gam = "/".join(str(r.get("resolution", "-")) for r in rs)
        lines.append(f"| {key} | {fmt_pct(float(np.mean(means)))} ± {100 * float(np.std(means)):.1f} | "
                     f"{fmt_pct(worst)} | {comms} | {gam} |")  # fmt: skip
    lines += ["", *[f"- {n}" for n in notes], ""]
    name = "urban_accuracy_quick" if args.quick else "urban_accuracy"
    write_results(name, {"seeds": seeds, "frames": frames, "areas": areas, "miou": mious, "rows": rows,
                         "notes": notes}, "\n".join(lines))  # fmt: skip
    print("\n".join(lines))


if __name__ == "__main__":
    main()
