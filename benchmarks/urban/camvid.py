"""Per-area accuracy on a REAL route made of the CamVid (SegNet) label sequences, no depth.

Areas = the four source sequences; each is split in halves and the halves interleaved, so every area
is revisited (benchmarks/urban/common.py). CamVid is monocular: the no-depth descriptors are Case 1
(existence), Jaccard, and Cases 2/3 on the documented monocular centroid fallbacks. Also reported:
the consecutive-chunking floor, and a ceiling diagnostic: how often a frame's nearest descriptors in
the *other* half of the route come from its own sequence (if that is low, no clustering of these
descriptors can merge the two halves of a sequence).

Each setting runs with the default sweep (route edges α = 4, revisit rule), the paper's sweep rule on
the plain graph, and a fixed γ = 1. Label-using diagnostics (never used to choose a setting): the best
partition of each sweep, a many-to-one score (each community as its majority area), the confusion of
route halves × communities, and the other-half link share per half.

    OMP_NUM_THREADS=1 python -m benchmarks.urban.camvid [--quick]
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from benchmarks.urban.common import fmt_pct, load_camvid_route, write_results
from mapping.config import UrbanConfig
from mapping.urban.descriptors import descriptors
from mapping.urban.evaluation import chunking_floor, per_area_accuracy
from mapping.urban.features import route_slots
from mapping.urban.pipeline import cluster_descriptors, run_communities
from mapping.urban.similarity import pairwise, prepare
from mapping.urban.similarity_graph import build_graph, revisit_edges


def halves(truth: np.ndarray) -> np.ndarray:
    """0 for a frame in its sequence's first visit, 1 in the revisit."""
    seen: list[int] = []
    out = np.zeros(len(truth), int)
    prev = None
    for i, a in enumerate(truth):
        if a != prev:
            seen.append(int(a))
            prev = a
        out[i] = seen.count(int(a)) - 1
    return out


def cross_half_knn(desc: np.ndarray, truth: np.ndarray, half: np.ndarray, k: int = 15) -> float:
    x = prepare(desc, "l2")
    s = pairwise(x[half == 1], x[half == 0], "l2")
    top = np.argsort(-s, axis=1)[:, :k]
    ref = truth[half == 0][top]
    pred = np.array([np.bincount(v, minlength=truth.max() + 1).argmax() for v in ref])
    return float(np.mean(pred == truth[half == 1]))


def other_half_links(desc: np.ndarray, seg: np.ndarray, k: int = 15) -> np.ndarray:
    """Per half (area·2 + visit), the share of its frames' k most similar frames *outside that half* that lie in the
    same area's other half (a label-using diagnostic: 1.0 = every descriptor link that leaves a stretch finds
    its revisit; the kNN graph cannot join two halves whose links go elsewhere)."""
    x = prepare(desc, "l2")
    s = pairwise(x, x, "l2")
    s[seg[:, None] == seg[None, :]] = -np.inf
    top = np.argsort(-s, axis=1)[:, :k]
    return np.array([float(np.mean(seg[top[seg == h]] == (h ^ 1))) for h in range(int(seg.max()) + 1)])


def revisit_link_ratio(desc: np.ndarray, seg: np.ndarray, cfg: UrbanConfig) -> np.ndarray:
    """Half × half: weight of the default kNN graph's revisit edges (beyond the temporal window) between two halves,
    over what a configuration model with the same per-half degrees expects (1 = chance; > 1 = the descriptors link
    the two halves; a label-using diagnostic). The revisit rule's modularity rewards merging halves whose ratio
    exceeds 1."""
    graph = build_graph(prepare(desc, cfg.similarity), cfg.similarity, kind="knn", k=cfg.knn, window=cfg.temporal_window)
    r = revisit_edges(graph, window=cfg.temporal_window)
    n = int(seg.max()) + 1
    w = np.zeros((n, n))
    np.add.at(w, (seg[r.edges[:, 0]], seg[r.edges[:, 1]]), r.weights)
    w = w + w.T - np.diag(np.diag(w))
    deg = w.sum(axis=1)
    return w / (np.outer(deg, deg) / deg.sum())


def majority_accuracy(truth: np.ndarray, membership: np.ndarray) -> float:
    """Mean per-area accuracy when every community goes to its majority area (many-to-one): what the
    one-to-one matching costs."""
    pred = np.empty_like(truth)
    for c in np.unique(membership):
        pred[membership == c] = np.bincount(truth[membership == c]).argmax()
    return float(np.mean([np.mean(pred[truth == a] == a) for a in np.unique(truth)]))


def confusion(seg: np.ndarray, membership: np.ndarray) -> np.ndarray:
    out = np.zeros((int(seg.max()) + 1, int(membership.max()) + 1), int)
    np.add.at(out, (seg, membership), 1)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    loaded = load_camvid_route()
    if loaded is None:
        return
    route, truth = loaded
    half = halves(truth)
    seg = 2 * truth + half
    settings = [("case1", "l2", "image_plane"), ("case1", "sad", "image_plane"), ("case1", "jaccard", "image_plane"),
                ("case2", "l2", "image_plane"), ("case3", "l2", "image_plane"), ("case2", "l2", "flat_ground"),
                ("case4", "l2", "flat_ground")]  # fmt: skip
    algos = ["leiden", "louvain"]
    if args.quick:
        settings, algos = settings[:1] + settings[5:6], ["leiden"]
    rows: list[dict[str, object]] = []
    slots_by_mode: dict[str, object] = {}
    confusions: dict[str, object] = {}
    # Each setting: the default sweep (route edges α = 4, revisit rule), the paper's sweep rule (plain Q, α = 1)
    # and a fixed γ = 1 (plain graph).
    runs = [("sweep", None, "revisit_modularity"), ("paper rule", None, "modularity"), ("fixed", 1.0, "modularity")]
    for case, sim, mono in settings:
        cfg0 = UrbanConfig(monocular=mono)  # type: ignore[arg-type]
        if mono not in slots_by_mode:
            t = time.perf_counter()
            slots_by_mode[mono] = (route_slots(route, cfg=cfg0), time.perf_counter() - t)
        slots, t_feat = slots_by_mode[mono]  # type: ignore[misc]
        desc = descriptors(slots, case=case)  # type: ignore[arg-type]
        for algo in algos:
            for how, gamma, rule in runs:
                cfg = UrbanConfig(descriptor=case, similarity=sim, algorithm=algo, monocular=mono,  # type: ignore[arg-type]
                                  resolution=gamma, resolution_rule=rule)  # type: ignore[arg-type]  # fmt: skip
                part, sweep, _ = cluster_descriptors(desc, cfg=cfg)
                acc = per_area_accuracy(truth, part.membership)
                best = None if sweep is None else max(per_area_accuracy(truth, p.membership).mean for p in sweep)
                rows.append({"case": case, "similarity": sim, "monocular": mono, "algorithm": algo, "run": how,
                             "temporal_weight": cfg.route_edge_weight, "resolution": part.resolution,
                             "swept": gamma is None, "mean": acc.mean, "per_area": acc.per_area,
                             "n_communities": part.n_communities, "best_swept_gamma": best,
                             "many_to_one": majority_accuracy(truth, part.membership),
                             "feature_seconds": t_feat})  # fmt: skip
                if (case, mono) == ("case2", "flat_ground") and how != "fixed":
                    confusions[f"{how}, {algo}"] = confusion(seg, part.membership).tolist()
                print(rows[-1], flush=True)
    # What `semmap communities ROUTE` gives with no flags (monocular="auto" resolves to flat ground here).
    t = time.perf_counter()
    res = run_communities(route.root, settings=UrbanConfig())
    ev = res.evaluation or {}
    defaults = {"monocular": res.monocular, "descriptor": res.descriptor, "similarity": res.similarity,
                "algorithm": res.algorithm, "resolution": res.resolution, "n_communities": res.n_communities,
                "mean": ev.get("mean_per_area"), "per_area": ev.get("per_area"), "seconds": time.perf_counter() - t}
    print("defaults", defaults, flush=True)
    hist = np.array([np.bincount(cv2.imread(str(f.labels), 0).ravel(), minlength=12)[:11] for f in route.frames], float)
    slots_ip = slots_by_mode["image_plane"][0]  # type: ignore[index]
    ceiling = {
        "case1": cross_half_knn(descriptors(slots_ip, case="case1"), truth, half),
        "case2 (image plane)": cross_half_knn(descriptors(slots_ip, case="case2"), truth, half),
        "class pixel histogram": cross_half_knn(hist, truth, half),
    }
    floors = {n: chunking_floor(truth, n).mean for n in (4, 8)}
    lines = [
        "# Urban per-area accuracy on the real CamVid route (no depth)",
        "",
        f"{len(truth)} label frames of 4 sequences (areas), halves interleaved A1 B1 C1 D1 A2 B2 C2 D2.",
        "",
        "Runs: **sweep** = the defaults (route edges α = 4 × similarity, γ by the revisit rule: max modularity on the "
        "edges beyond the temporal window); **paper rule** = γ by max plain modularity on the plain graph (α = 1, "
        "the defaults before); **fixed** = γ = 1 on the plain graph. Diagnostics that use the labels (never used to "
        "choose anything): *best γ* = the best partition of the sweep, *many-to-one* = each community scored "
        "as its majority area.",
        "",
        f"**Defaults** (`semmap communities ROUTE` with no flags; centroids `auto` -> {defaults['monocular']}, "
        f"{defaults['descriptor']}, {defaults['similarity']}, {defaults['algorithm']}): "
        f"**{fmt_pct(defaults['mean'])}** mean per-area ("
        + " / ".join(fmt_pct(v) for v in (defaults["per_area"] or {}).values())  # type: ignore[union-attr]
        + f"), {defaults['n_communities']} communities at γ = {defaults['resolution']}.",
        "",
        "| descriptor | similarity | centroids | algorithm | run | γ | mean per-area | per area | communities "
        "| best γ | many-to-one |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        per = " / ".join(fmt_pct(v) for v in r["per_area"].values())  # type: ignore[union-attr]
        lines.append(f"| {r['case']} | {r['similarity']} | {r['monocular']} | {r['algorithm']} | {r['run']} | "
                     f"{r['resolution']} | {fmt_pct(float(r['mean']))} | {per} | {r['n_communities']} | "  # type: ignore[arg-type]
                     f"{fmt_pct(r['best_swept_gamma'])} | {fmt_pct(float(r['many_to_one']))} |")  # type: ignore[arg-type]  # fmt: skip
    seg_names = [f"{'ABCD'[h // 2]}{h % 2 + 1}" for h in range(int(seg.max()) + 1)]
    lines += ["", "Confusion, Case 2 flat ground: rows = halves (A1 = sequence 0's first visit, A2 its revisit; "
              "sizes " + ", ".join(f"{n} {int(np.sum(seg == h))}" for h, n in enumerate(seg_names)) + "), "
              "columns = communities in order of first appearance.", ""]  # fmt: skip
    for name, mat in confusions.items():
        lines += [f"- {name}: " + "; ".join(f"{seg_names[h]} {' '.join(str(v) for v in row)}"
                                            for h, row in enumerate(mat))]  # type: ignore[union-attr]  # fmt: skip
    d_fg = descriptors(slots_by_mode["flat_ground"][0], case="case2")  # type: ignore[index]
    links = {"case2 flat ground": other_half_links(d_fg, seg),
             "case1": other_half_links(descriptors(slots_by_mode["image_plane"][0], case="case1"), seg)}  # type: ignore[index]
    lines += ["", "Other-half links (labels used): share of each half's 15 most similar frames outside that half "
              "that lie in its own area's other half:", "",
              "| descriptor | " + " | ".join(seg_names) + " |", "|---|" + "---|" * len(seg_names)]  # fmt: skip
    lines += [f"| {k} | " + " | ".join(fmt_pct(float(v)) for v in vals) + " |" for k, vals in links.items()]
    ratio = revisit_link_ratio(d_fg, seg, UrbanConfig())
    lines += ["", "Revisit links between halves (labels used; Case 2 flat ground, the default kNN graph's edges beyond "
              "the temporal window): weight between two halves over the configuration-model expectation (1 = chance).",
              "", "| | " + " | ".join(seg_names) + " |", "|---|" + "---|" * len(seg_names)]  # fmt: skip
    lines += [f"| {seg_names[i]} | " + " | ".join(f"{v:.2f}" for v in ratio[i]) + " |" for i in range(len(seg_names))]
    lines += ["", "Floor (consecutive chunks): " + ", ".join(f"{n} chunks {fmt_pct(v)}" for n, v in floors.items()),
              "", "Ceiling diagnostic: 15-NN vote of a revisit frame among the first-visit frames picks its own "
              "sequence in " + ", ".join(f"{k} {fmt_pct(v)}" for k, v in ceiling.items()) + " of frames.", ""]  # fmt: skip
    write_results("urban_camvid_quick" if args.quick else "urban_camvid",
                  {"defaults": defaults, "revisit_link_ratio": ratio.tolist(), "rows": rows, "floor": floors, "ceiling": ceiling, "frames": len(truth), "confusion": confusions,
                   "other_half_links": {k: v.tolist() for k, v in links.items()}}, "\n".join(lines))  # fmt: skip
    print("\n".join(lines))


if __name__ == "__main__":
    main()
