"""How stable is the CamVid score, and do the remaining levers move it? (issue 7, the 85 % goal)

1. **Seed stability**: the default (Case 2 flat ground, L2, kNN graph, route edges α = 4, γ sweep with the
   revisit rule) run with 20 disjoint seed blocks (``seed`` = 0, 1000, 2000, ...), for Leiden and Louvain with
   ``n_seeds`` = 5 (the default), 10 and 20 restarts per γ, Case 1 too, and two variants of section 3
   (per-frame consensus, sequence similarity w = 1). Reported: mean / sd / min / max of the
   mean per-area accuracy, the share of blocks at ≥ 85 %, and the distinct outcomes (accuracy, chosen γ,
   communities, the kept partition's revisit modularity — the rule's label-free objective).
2. **Leiden vs Louvain modularity**: at every swept γ, the best modularity at γ over 20 seeds (the
   optimiser's objective) and the revisit modularity of that partition (the rule's), with its accuracy.
3. **Variants under the fold protocol of benchmarks/urban/camvid_folds.py** (choose a parameter on the tuning
   sequences' sub-route, score the held-out ones; 6 pair folds and leave-one-sequence-out), Case 2 flat ground:
   - per-frame consensus over the seed runs as the partition (runs aligned to the max-modularity one by
     Hungarian overlap, each frame takes its majority community) instead of the max-modularity run;
   - sequence similarity w ∈ {0, 1, 2, 3}: the similarity of frames i, j is the mean of s(i+t, j+t) over
     |t| ≤ w (SeqSLAM-style matching of route stretches, a temporal window on the similarity itself; kNN and
     weights from it), computed densely here (701 frames; a prototype, not the library's graph builder);
   - the resolution ρ of the revisit modularity that scores the sweep ρ ∈ {0.75, 1, 1.25, 1.5} (1 = default).
   Ties on the tuning score go to the default value.

Labels are used only to score; nothing here sets a default.

    OMP_NUM_THREADS=1 python -m benchmarks.urban.camvid_seeds [--blocks 20]
"""

from __future__ import annotations

import argparse
from collections import Counter
from collections.abc import Callable

import numpy as np

import mapping.urban.communities as communities
from benchmarks.urban.common import camvid_slots, fmt_pct, write_results
from mapping.config import UrbanConfig
from mapping.urban.descriptors import descriptors
from mapping.urban.evaluation import per_area_accuracy
from mapping.urban.pipeline import cluster_descriptors, communities_of_graph
from mapping.urban.similarity import pairwise, prepare
from mapping.urban.similarity_graph import SimilarityGraph, build_graph, revisit_edges

PAIRS = ((0, 1), (2, 3), (0, 2), (1, 3), (0, 3), (1, 2))
WHOLE = (0, 1, 2, 3)


def complement(s: tuple[int, ...]) -> tuple[int, ...]:
    return tuple(a for a in range(4) if a not in s)


SUBSETS = list(PAIRS) + [complement((h,)) for h in range(4)] + [WHOLE]


def revisit_q(desc: np.ndarray, membership: np.ndarray, cfg: UrbanConfig, resolution: float = 1.0) -> float:
    g = build_graph(prepare(desc, cfg.similarity), cfg.similarity, kind="knn", k=cfg.knn, window=cfg.temporal_window)
    return communities.modularity(revisit_edges(g, window=cfg.temporal_window).to_igraph(), membership,
                                  resolution=resolution)  # fmt: skip


def seed_stability(desc: np.ndarray, truth: np.ndarray, cfg: UrbanConfig, blocks: int,
                   variant: str = "max modularity") -> dict[str, object]:
    """The score over ``blocks`` disjoint seed blocks; ``variant``: "max modularity" (the library), "consensus"
    (per-frame majority over the runs) or "sequence w=1" (the sequence similarity of section 3)."""
    outcomes = []
    for b in range(blocks):
        c = cfg.model_copy(update={"seed": 1000 * b})
        if variant == "sequence w=1":
            part, _ = communities_of_graph(sequence_graph(prepare(desc, c.similarity), 1, c), cfg=c)
        else:
            rule = consensus_partition if variant == "consensus" else None
            part, _, _ = cluster_descriptors(desc, cfg=c, partition=rule)
        acc = per_area_accuracy(truth, part.membership).mean
        outcomes.append((round(acc, 4), part.resolution, part.n_communities, round(revisit_q(desc, part.membership, cfg), 4)))
    a = np.array([o[0] for o in outcomes])
    return {"mean": float(a.mean()), "sd": float(a.std()), "min": float(a.min()), "max": float(a.max()),
            "share_ge_85": float(np.mean(a >= 0.85)), "blocks": blocks,
            "outcomes": [[*o, n] for o, n in Counter(outcomes).most_common()]}  # fmt: skip


def consensus_partition(g, *, algorithm, implementation, resolution, seed=0, n_seeds=5, should_cancel=None):  # type: ignore[no-untyped-def]
    """Per-frame majority over the seed runs, aligned to the max-modularity run (a drop-in for best_partition)."""
    best = communities.best_partition(g, algorithm=algorithm, implementation=implementation, resolution=resolution,
                                      seed=seed, n_seeds=n_seeds)  # fmt: skip
    k = best.n_communities
    votes = np.zeros((len(best.membership), k + 1))
    for s in range(seed, seed + n_seeds):
        m = communities.partition_once(g, algorithm=algorithm, implementation=implementation, resolution=resolution, seed=s)
        a = communities.align(best.membership, m)
        np.add.at(votes, (np.arange(len(a)), np.where(a < 0, k, a)), 1)
    votes[:, k] = -1  # a frame's unmatched runs never win
    m = communities._relabel(votes.argmax(1))
    return communities.Partition(m, communities.modularity(g, m, resolution=resolution), resolution, best.seed,
                                 votes.max(1) / n_seeds, best.runs)  # fmt: skip


def sequence_graph(x: np.ndarray, w: int, cfg: UrbanConfig) -> SimilarityGraph:
    """kNN ∪ temporal window on the sequence similarity mean_{|t|≤w} s(i+t, j+t), weighted by it."""
    s = pairwise(x, x, cfg.similarity)
    n = len(x)
    if w > 0:
        acc, cnt = np.zeros_like(s), np.zeros_like(s)
        for t in range(-w, w + 1):
            lo, hi = max(0, -t), min(n, n - t)
            acc[lo:hi, lo:hi] += s[lo + t : hi + t, lo + t : hi + t]
            cnt[lo:hi, lo:hi] += 1
        s = acc / cnt
    m = s.copy()
    np.fill_diagonal(m, -np.inf)
    top = np.argsort(-m, axis=1, kind="stable")[:, : cfg.knn]
    e = [np.column_stack([np.repeat(np.arange(n), cfg.knn), top.ravel()])]
    e += [np.column_stack([np.arange(n - d), np.arange(d, n)]) for d in range(1, cfg.temporal_window + 1)]
    edges = np.unique(np.sort(np.concatenate(e), axis=1), axis=0)
    wts = s[edges[:, 0], edges[:, 1]]
    return SimilarityGraph(n, edges[wts > 0], wts[wts > 0], "knn")


def choose_at(parts: list[communities.Partition], score: SimilarityGraph, rho: float) -> communities.Partition:
    """choose_resolution with the revisit modularity taken at resolution ρ (ρ = 1 is the library's rule)."""
    return communities.choose_resolution(parts, g=score.to_igraph(), resolution=rho)


def fold_table(name: str, values: list[object], default: object,
               score: Callable[[tuple[int, ...], object], tuple[float, dict[int, float]]]) -> tuple[list[str], dict[str, object]]:  # fmt: skip
    table = {(sub, v): score(sub, v) for sub in SUBSETS for v in values}
    lines = [f"### {name}", "", "| value | " + " | ".join("+".join(map(str, p)) for p in PAIRS) + " | pairs mean | "
             + " | ".join("−" + str(h) for h in range(4)) + " | whole route | whole per area |",
             "|---|" + "---|" * (len(PAIRS) + 7)]  # fmt: skip
    for v in values:
        pm = float(np.mean([table[(p, v)][0] for p in PAIRS]))
        lines.append(f"| {v}{' (default)' if v == default else ''} | " + " | ".join(fmt_pct(table[(p, v)][0]) for p in PAIRS)
                     + f" | {fmt_pct(pm)} | " + " | ".join(fmt_pct(table[(complement((h,)), v)][0]) for h in range(4))
                     + f" | {fmt_pct(table[(WHOLE, v)][0])} | "
                     + " / ".join(fmt_pct(x) for x in table[(WHOLE, v)][1].values()) + " |")  # fmt: skip

    def pick(tune: tuple[int, ...]) -> object:
        return max(values, key=lambda v: (round(table[(tune, v)][0], 4), v == default))

    pairs = [(t, pick(t), table[(complement(t), pick(t))][0]) for t in PAIRS]
    loso = [(h, pick(complement((h,))), table[(WHOLE, pick(complement((h,))))][1][h]) for h in range(4)]
    pm, lm = float(np.mean([v for *_, v in pairs])), float(np.mean([v for *_, v in loso]))
    dp = float(np.mean([table[(complement(p), default)][0] for p in PAIRS]))
    lines += ["", "Chosen on the tuning sequences: pair folds " + "; ".join(f"{'+'.join(map(str, t))} → {c} → {fmt_pct(v)}"
              for t, c, v in pairs) + f" (held-out mean **{fmt_pct(pm)}**, fixed default {fmt_pct(dp)}); LOSO "
              + "; ".join(f"−{h} → {c} → {fmt_pct(v)}" for h, c, v in loso)
              + f" (held-out mean **{fmt_pct(lm)}**, fixed default {fmt_pct(table[(WHOLE, default)][0])}).", ""]  # fmt: skip
    payload = {"scores": [{"subset": list(s), "value": v, "mean": r[0]} for (s, v), r in table.items()],
               "pair_folds": pm, "loso": lm, "default_pair_folds": dp}  # fmt: skip
    return lines, payload


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--blocks", type=int, default=20)
    args = ap.parse_args()
    loaded = camvid_slots()
    if loaded is None:
        return
    truth, slots, slots_ip = loaded
    d2, d1 = descriptors(slots, case="case2"), descriptors(slots_ip, case="case1")
    payload: dict[str, object] = {"frames": len(truth)}
    lines = ["# CamVid route: seed stability of the score, and the remaining levers", "",
             f"{len(truth)} frames, 4 sequences (areas), halves interleaved. Defaults: Case 2 flat ground, L2, kNN "
             "15 + window 8, route edges α = 4, γ sweep with the revisit rule.", "",
             f"## 1. Seed stability ({args.blocks} disjoint seed blocks: seed = 0, 1000, ...)", "",
             "| descriptor | algorithm | partition | restarts per γ | mean | sd | min | max | blocks ≥ 85 % | outcomes "
             "(accuracy, γ, communities, revisit Q: blocks) |", "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    stab: dict[str, object] = {}
    runs = [(c, a, "max modularity", n) for c in ("case2", "case1") for a in ("leiden", "louvain")
            for n in ((5, 10, 20) if c == "case2" else (5, 20))]
    runs += [("case2", "leiden", v, n) for v in ("consensus", "sequence w=1") for n in (5, 20)]
    for cname, algo, variant, ns in runs:
        desc = d2 if cname == "case2" else d1
        cfg = UrbanConfig(descriptor=cname, algorithm=algo, n_seeds=ns)  # type: ignore[arg-type]
        r = seed_stability(desc, truth, cfg, args.blocks, variant)
        stab[f"{cname} {algo} {variant} {ns}"] = r
        out = "; ".join(f"{fmt_pct(o[0])}, {o[1]}, {o[2]}, {o[3]:.4f}: {o[4]}" for o in r["outcomes"])  # type: ignore[union-attr]
        lines.append(f"| {cname} | {algo} | {variant} | {ns} | {fmt_pct(r['mean'])} | {100 * r['sd']:.1f} | "  # type: ignore[arg-type]
                     f"{fmt_pct(r['min'])} | {fmt_pct(r['max'])} | {r['share_ge_85']:.0%} | {out} |")  # type: ignore[arg-type]  # fmt: skip
        print(lines[-1], flush=True)
    payload["seed_stability"] = stab
    # 2. Leiden vs Louvain: the optimiser's objective at each γ vs the rule's and the score.
    lines += ["", "## 2. Leiden vs Louvain at each swept γ (Case 2, 20 restarts, seed 0)", "",
              "| γ | Leiden Q(γ) | Leiden revisit Q | Leiden communities | Leiden accuracy | Louvain Q(γ) | "
              "Louvain revisit Q | Louvain communities | Louvain accuracy |", "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    sweeps = {}
    for algo in ("leiden", "louvain"):
        cfg = UrbanConfig(algorithm=algo, n_seeds=20)  # type: ignore[arg-type]
        chosen, parts, _ = cluster_descriptors(d2, cfg=cfg)
        sweeps[algo] = [(p.resolution, p.modularity, revisit_q(d2, p.membership, cfg), p.n_communities,
                         per_area_accuracy(truth, p.membership).mean, p is chosen) for p in parts or []]  # fmt: skip
    for le, lo in zip(sweeps["leiden"], sweeps["louvain"]):
        cells = [f"{le[0]}", f"{le[1]:.4f}", f"{le[2]:.4f}{' ←' if le[5] else ''}", str(le[3]), fmt_pct(le[4]),
                 f"{lo[1]:.4f}", f"{lo[2]:.4f}{' ←' if lo[5] else ''}", str(lo[3]), fmt_pct(lo[4])]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "← = the partition the revisit rule keeps.", ""]
    payload["leiden_vs_louvain"] = sweeps
    # 3. Variants under the fold protocol.
    lines += ["## 3. Variants, chosen on held-out sequences (Case 2 flat ground, Leiden, 5 restarts)", ""]
    cfg = UrbanConfig()

    def sub_desc(sub: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        sel = np.flatnonzero(np.isin(truth, sub))
        return d2[sel], truth[sel]

    def consensus_score(sub: tuple[int, ...], v: object) -> tuple[float, dict[int, float]]:
        x, t = sub_desc(sub)
        part, _, _ = cluster_descriptors(x, cfg=cfg, partition=consensus_partition if v == "consensus" else None)
        acc = per_area_accuracy(t, part.membership)
        return acc.mean, acc.per_area

    def sequence_score(sub: tuple[int, ...], w: object) -> tuple[float, dict[int, float]]:
        x, t = sub_desc(sub)
        part, _ = communities_of_graph(sequence_graph(prepare(x, cfg.similarity), int(w), cfg), cfg=cfg)  # type: ignore[call-overload]
        acc = per_area_accuracy(t, part.membership)
        return acc.mean, acc.per_area

    def rho_score(sub: tuple[int, ...], rho: object) -> tuple[float, dict[int, float]]:
        x, t = sub_desc(sub)
        _, parts, graph = cluster_descriptors(x, cfg=cfg)
        part = choose_at(parts or [], revisit_edges(graph, window=cfg.temporal_window), float(rho))  # type: ignore[arg-type]
        acc = per_area_accuracy(t, part.membership)
        return acc.mean, acc.per_area

    variants = {}
    for name, values, default, fn in (
        ("partition: max-modularity run vs per-frame consensus over the 5 runs", ["max modularity", "consensus"],
         "max modularity", consensus_score),
        ("sequence similarity window w (frames)", [0, 1, 2, 3], 0, sequence_score),
        ("resolution ρ of the revisit modularity", [0.75, 1.0, 1.25, 1.5], 1.0, rho_score),
    ):  # fmt: skip
        tl, pl = fold_table(name, values, default, fn)  # type: ignore[arg-type]
        lines += tl
        variants[name] = pl
        print("\n".join(tl), flush=True)
    payload["variants"] = variants
    write_results("urban_camvid_seeds", payload, "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
