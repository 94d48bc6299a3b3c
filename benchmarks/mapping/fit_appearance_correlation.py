"""Fit the appearance correlation τ of the semantic layer on held-out simulated tours (docs/semantic-layer.md).

Model (``FactorGraphSemantics(appearance_correlation=τ)``): a region r of category c has one appearance
A_r ~ P(A | c); each node's appearance a_n equals A_r with probability τ, else it is drawn from P(a | c) on
its own (τ = 0: Fig. 4's independent a_n). For a region with classifier evidence e_n(a) at its nodes

    P(evidence_r | c; τ) = Σ_A P(A | c) Π_n [τ e_n(A) + (1 − τ) Σ_a P(a | c) e_n(a)],

(``appearance_outliers="marginal"``: the (1 − τ) branch draws from Σ_c P(c) P(a | c) instead of P(a | c)),
and τ is the maximum-likelihood value over the regions of simulated tours of generated floors
``--seeds`` (default 100–119, disjoint from the language / semantic benchmarks' 0–19 and from the P(a | C)
fit's 200–205), with c each region's majority true category, on a grid of step 0.01. Two groupings:

- ``map``: the regions of the ML particle after ``semmap map`` without language and with Fig. 4's independent
  appearance (what the layer sees,
  including segmentation errors: corridor nodes in a room's region) — the grouping adopted;
- ``truth``: the true rooms (an upper bound; the simulator gives each room one appearance class).

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.fit_appearance_correlation [--seeds 100-119]
    → benchmarks/results/semantic_appearance_correlation.json
"""

from __future__ import annotations

import argparse
import json
import tempfile
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from benchmarks.language.common import simulated_tour
from benchmarks.provenance import write_results
from mapping.config import LanguageConfig, SemmapConfig
from mapping.io.truth import read_truth
from mapping.pipeline import map_path

ROOT = Path(__file__).resolve().parents[2]

OUT = ROOT / "benchmarks" / "results" / "semantic_appearance_correlation.json"
GRID = np.round(np.linspace(0.0, 1.0, 101), 2)


def region_loglik(ev: np.ndarray, table_c: np.ndarray, grid: np.ndarray, outlier: np.ndarray | None = None) -> np.ndarray:
    """log P(evidence of one region | c; τ) for every τ of ``grid``; ``ev`` (n, A) log e_n, ``table_c`` (A,)
    = P(A | c); ``outlier`` (A,) where a node not sharing A_r draws from (default ``table_c``: "category")."""
    ex = np.exp(ev - ev.max(axis=1, keepdims=True))
    const = ev.max(axis=1).sum()
    mix = ex @ (table_c if outlier is None else outlier)  # (n,)
    # (τ, n, A): τ e_n(A) + (1 − τ) mix_n
    per = grid[:, None, None] * ex[None] + (1.0 - grid)[:, None, None] * mix[None, :, None]
    s = np.log(np.maximum(per, 1e-300)).sum(axis=1) + np.log(np.maximum(table_c, 1e-300))[None]  # (τ, A)
    m = s.max(axis=1)
    return const + m + np.log(np.exp(s - m[:, None]).sum(axis=1))


def groups_of_tour(tour: Path) -> dict[str, list[tuple[str, np.ndarray]]]:
    cfg = SemmapConfig().model_copy(update={"language": LanguageConfig(enabled=False)})
    cfg = cfg.model_copy(update={"semantics": cfg.semantics.model_copy(update={"appearance_correlation": 0.0,
                                                                        "appearance_outliers": "category"})})
    mapper, _ = map_path(tour, config=cfg)
    truth = read_truth(tour / "truth.jsonl")
    p = mapper.ml_particle()
    sem = p.semantics
    rec = [truth.at(n.t) for n in mapper.nodes]
    by: dict[str, dict[object, list[int]]] = {"map": defaultdict(list), "truth": defaultdict(list)}
    for i in range(len(mapper.nodes)):
        if not np.any(sem.node_evidence(i)):
            continue  # no classifier output at this node
        by["map"][p.topology.region_of[i]].append(i)
        by["truth"][rec[i].region].append(i)
    out: dict[str, list[tuple[str, np.ndarray]]] = {}
    for name, groups in by.items():
        out[name] = []
        for nodes in groups.values():
            cat = Counter(rec[i].category for i in nodes).most_common(1)[0][0]
            if cat in sem.categories:
                out[name].append((cat, np.array([sem.node_evidence(i) for i in nodes])))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="100-119", help="first-last simulate seeds")
    ap.add_argument("--tours", type=Path, default=None, help="keep the simulated tours here (reused when present)")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    lo, hi = (int(x) for x in args.seeds.split("-"))
    seeds = list(range(lo, hi + 1))
    from mapping.semantics import default_semantic_model

    model = default_semantic_model()
    marginal = model.prior @ model.appearance_table
    ll = {f"{g}/{o}": np.zeros(len(GRID)) for g in ("map", "truth") for o in ("category", "marginal")}
    regions = {"map": 0, "truth": 0}
    per_tour = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in seeds:
            tour = simulated_tour(args.tours or Path(tmp), seed)
            groups = groups_of_tour(tour)
            row = {"seed": seed}
            for name, items in groups.items():
                regions[name] += len(items)
                for o in ("category", "marginal"):
                    t_ll = np.zeros(len(GRID))
                    for cat, ev in items:
                        t_ll += region_loglik(ev, model.appearance_table[model.category_names.index(cat)], GRID,
                                              None if o == "category" else marginal)
                    ll[f"{name}/{o}"] += t_ll
                    row[f"{name}/{o}"] = float(GRID[int(np.argmax(t_ll))])
            per_tour.append(row)
            print(row, flush=True)
    report = {
        "seeds": seeds,
        "grid_step": 0.01,
        "regions": regions,
        "tau_ml": {k: float(GRID[int(np.argmax(v))]) for k, v in ll.items()},
        "loglik_at": {k: {str(t): float(v[int(round(t * 100))]) for t in (0.0, 0.5, 0.8, 0.9, 0.95, 0.99, 1.0)}
                      for k, v in ll.items()},
        "per_tour_ml": per_tour,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_results(args.out, report)
    print(json.dumps({k: report[k] for k in ("regions", "tau_ml", "loglik_at")}, indent=1))


if __name__ == "__main__":
    main()
