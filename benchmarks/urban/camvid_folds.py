"""Leave-sequences-out choice of the graph settings on the CamVid route (more folds than benchmarks/urban/camvid_temporal.py).

benchmarks/urban/camvid_temporal.py chose the route-edge weight α on one split of the four sequences (0-1 | 2-3). Here
every choice is repeated over more folds, each choosing without the held-out sequences' labels:

- **pair folds**: the 3 ways to split the 4 sequences into two pairs, both directions (6 folds); a setting is
  chosen on one pair's sub-route (its frames in route order: X1 Y1 X2 Y2) and scored on the other pair's.
- **leave-one-sequence-out (LOSO)**: a setting is chosen on the sub-route of the other three sequences and
  the held-out sequence is scored by its per-area accuracy on the whole route at that setting (the matching
  uses every area, the choice never saw the held-out sequence's labels).

Settings: α ∈ {2, 3, 4, 6, 8} (``temporal_weight``) × (k, temporal window) ∈ {(15, 8), (30, 16)}, γ by the
default sweep and revisit rule, Leiden; Case 2 on flat-ground centroids (the default on this route) and
Case 1 (no metric at all). Ties on the tuning score go to the current default (α = 4, k = 15, window = 8),
then to the α nearest 4.

    OMP_NUM_THREADS=1 python -m benchmarks.urban.camvid_folds
"""

from __future__ import annotations

import argparse

import numpy as np

from benchmarks.urban.common import camvid_slots, fmt_pct, write_results
from mapping.config import UrbanConfig
from mapping.urban.descriptors import descriptors
from mapping.urban.evaluation import per_area_accuracy
from mapping.urban.pipeline import cluster_descriptors

ALPHAS = (2.0, 3.0, 4.0, 6.0, 8.0)
GRAPHS = ((15, 8), (30, 16))
DEFAULT = (4.0, (15, 8))
PAIRS = ((0, 1), (2, 3), (0, 2), (1, 3), (0, 3), (1, 2))


def complement(s: tuple[int, ...]) -> tuple[int, ...]:
    return tuple(a for a in range(4) if a not in s)


def main() -> None:
    loaded = camvid_slots()
    if loaded is None:
        return
    truth, slots, slots_ip = loaded
    cases = {"case2 flat ground": descriptors(slots, case="case2"), "case1": descriptors(slots_ip, case="case1")}
    configs = [(a, kw) for a in ALPHAS for kw in GRAPHS]
    subsets = list(PAIRS) + [complement((h,)) for h in range(4)] + [(0, 1, 2, 3)]
    lines = ["# CamVid route: leave-sequences-out choice of α and the graph (Leiden, default sweep and revisit rule)",
             "", f"{len(truth)} frames, 4 sequences. Scores = mean per-area accuracy on each sub-route (pairs: X1 Y1 X2 "
             "Y2; triples: X1 Y1 Z1 X2 Y2 Z2). Ties on the tuning score go to the default (α = 4, k = 15, window 8).",
             ""]  # fmt: skip
    payload: dict[str, object] = {"frames": len(truth), "cases": {}}
    for cname, desc in cases.items():
        base = UrbanConfig(descriptor=cname[:5])  # type: ignore[arg-type]
        score: dict[tuple[object, ...], tuple[float, dict[str, float]]] = {}
        for sub in subsets:
            sel = np.flatnonzero(np.isin(truth, sub))
            for a, (k, win) in configs:
                cfg = base.model_copy(update={"temporal_weight": a, "knn": k, "temporal_window": win})
                part, _, _ = cluster_descriptors(desc[sel], cfg=cfg)
                acc = per_area_accuracy(truth[sel], part.membership)
                score[(sub, a, (k, win))] = (acc.mean, {str(key): v for key, v in acc.per_area.items()})
            print(cname, sub, flush=True)

        def pick(tune: tuple[int, ...], cands: list[tuple[float, tuple[int, int]]]) -> tuple[float, tuple[int, int]]:
            return max(cands, key=lambda c: (round(score[(tune, *c)][0], 4), c == DEFAULT, -abs(c[0] - 4.0)))

        lines += [f"## {cname}", "", "| α | k, window | " + " | ".join("+".join(map(str, p)) for p in PAIRS)
                  + " | pairs mean | " + " | ".join("−" + str(h) for h in range(4)) + " | whole route |",
                  "|---|---|" + "---|" * (len(PAIRS) + 6)]  # fmt: skip
        for c in configs:
            cells = [fmt_pct(score[(p, *c)][0]) for p in PAIRS]
            pm = float(np.mean([score[(p, *c)][0] for p in PAIRS]))
            tri = [fmt_pct(score[(complement((h,)), *c)][0]) for h in range(4)]
            mark = " (default)" if c == DEFAULT else ""
            lines.append(f"| {c[0]:g}{mark} | {c[1][0]}, {c[1][1]} | " + " | ".join(cells) + f" | {fmt_pct(pm)} | "
                         + " | ".join(tri) + f" | {fmt_pct(score[((0, 1, 2, 3), *c)][0])} |")  # fmt: skip
        folds: dict[str, object] = {}
        lines += ["", "| selection | folds (tuned on → chosen α, k/window → held-out score) | held-out mean |",
                  "|---|---|---|"]  # fmt: skip
        for sname, cands in (("α only", [(a, GRAPHS[0]) for a in ALPHAS]), ("α × graph", configs)):
            pair_rows = []
            for tune in PAIRS:
                c = pick(tune, cands)
                pair_rows.append((tune, c, score[(complement(tune), *c)][0]))
            loso_rows = []
            for h in range(4):
                c = pick(complement((h,)), cands)
                loso_rows.append(((h,), c, score[((0, 1, 2, 3), *c)][1][str(h)]))
            for fname, rows in (("pair folds", pair_rows), ("LOSO", loso_rows)):
                desc_rows = "; ".join(f"{'+'.join(map(str, t)) if fname == 'pair folds' else '−' + str(t[0])} → "
                                      f"{c[0]:g}, {c[1][0]}/{c[1][1]} → {fmt_pct(v)}" for t, c, v in rows)  # fmt: skip
                mean = float(np.mean([v for *_, v in rows]))
                lines.append(f"| {sname}, {fname} | {desc_rows} | {fmt_pct(mean)} |")
                folds[f"{sname}, {fname}"] = {"folds": [{"tuned": list(t) if fname == "pair folds" else complement(t),
                                                         "chosen": [c[0], list(c[1])], "held_out": v}
                                                        for t, c, v in rows], "mean": mean}  # fmt: skip
        d_pairs = float(np.mean([score[(complement(p), *DEFAULT)][0] for p in PAIRS]))
        d_loso = float(np.mean([score[((0, 1, 2, 3), *DEFAULT)][1][str(h)] for h in range(4)]))
        lines += [f"| fixed default (α = 4, 15/8), pair folds | — | {fmt_pct(d_pairs)} |",
                  f"| fixed default, LOSO (= the whole route) | — | {fmt_pct(d_loso)} |", ""]  # fmt: skip
        payload["cases"][cname] = {  # type: ignore[index]
            "scores": [{"subset": list(s), "temporal_weight": a, "knn": kw[0], "temporal_window": kw[1], "mean": v[0],
                        "per_area": v[1]} for (s, a, kw), v in score.items()],
            "selection": folds, "default_pair_folds": d_pairs, "default_loso": d_loso,
        }  # fmt: skip
    # The monocular fallback itself, chosen the same way (Case 2, default graph and sweep): what "auto" picks on a
    # route without depth.
    d_ip = descriptors(slots_ip, case="case2")
    fb: dict[tuple[tuple[int, ...], str], tuple[float, dict[str, float]]] = {}
    for sub in subsets:
        sel = np.flatnonzero(np.isin(truth, sub))
        for mode, desc in (("flat_ground", cases["case2 flat ground"]), ("image_plane", d_ip)):
            part, _, _ = cluster_descriptors(desc[sel], cfg=UrbanConfig())
            acc = per_area_accuracy(truth[sel], part.membership)
            fb[(sub, mode)] = (acc.mean, {str(key): v for key, v in acc.per_area.items()})
    modes = ("flat_ground", "image_plane")

    def pick_mode(tune: tuple[int, ...]) -> str:
        return max(modes, key=lambda m: (round(fb[(tune, m)][0], 4), m == "flat_ground"))

    pair_sel = [(t, pick_mode(t), fb[(complement(t), pick_mode(t))][0]) for t in PAIRS]
    loso_sel = [(h, pick_mode(complement((h,))), fb[((0, 1, 2, 3), pick_mode(complement((h,))))][1][str(h)])
                for h in range(4)]  # fmt: skip
    lines += ["## Centroid fallback (Case 2, defaults otherwise)", "",
              "| centroids | " + " | ".join("+".join(map(str, p)) for p in PAIRS) + " | "
              + " | ".join("−" + str(h) for h in range(4)) + " | whole route |", "|---|" + "---|" * (len(PAIRS) + 5)]
    for m in modes:
        lines.append(f"| {m} | " + " | ".join(fmt_pct(fb[(p, m)][0]) for p in PAIRS) + " | "
                     + " | ".join(fmt_pct(fb[(complement((h,)), m)][0]) for h in range(4))
                     + f" | {fmt_pct(fb[((0, 1, 2, 3), m)][0])} |")  # fmt: skip
    lines += ["", "Chosen on the tuning sequences: pair folds " + "; ".join(
        f"{'+'.join(map(str, t))} → {m} → {fmt_pct(v)}" for t, m, v in pair_sel)
        + f" (held-out mean {fmt_pct(float(np.mean([v for *_, v in pair_sel])))}); LOSO " + "; ".join(
        f"−{h} → {m} → {fmt_pct(v)}" for h, m, v in loso_sel)
        + f" (held-out mean {fmt_pct(float(np.mean([v for *_, v in loso_sel])))}).", ""]  # fmt: skip
    payload["fallback"] = {
        "scores": [{"subset": list(s), "monocular": m, "mean": v[0], "per_area": v[1]} for (s, m), v in fb.items()],
        "pair_folds": [{"tuned": list(t), "chosen": m, "held_out": v} for t, m, v in pair_sel],
        "loso": [{"held_out_sequence": h, "chosen": m, "held_out": v} for h, m, v in loso_sel],
    }
    write_results("urban_camvid_folds", payload, "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    # No options: --help prints what the benchmark does and writes.
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
