"""Fit γ_rel (``LanguageConfig.relation_sharpness``): p(rel | figure, landmark) = score^γ per relation.

The relation models (``mapping/language/relations.py``) are closed-form with hand-set widths; G³ learns its
relation factors from a corpus. Here one exponent per relation is estimated from annotated tours that are not
the benchmark's (simulated seeds 100 and up; the benchmark uses 0-19): γ > 1 sharpens a model that calls too
many regions related, γ < 1 flattens one that is too strict. For every allocentric clause grounded in every
particle (latest grounding of each utterance) the score vector of every landmark combination, its weight and
which candidate regions hold the true referent (majority of their nodes) are recorded; for each relation γ
maximises the mean log-probability of the truth under the grounding's referent prior (and, jointly with γ, a
floor ε: p = ε + (1 − ε) score^γ, the relation model's chance of being wrong about a region),
log(ρ Σ_{f ∋ referent} Φ_f / (ΣΦ + ν)) or, for a referent no region holds, log(1 − ρ ΣΦ / (ΣΦ + ν)), with
Φ_f = Σ_c w_c s_c(f)^γ / Σ_c w_c, at the configured ρ and ν.

Run: ``OMP_NUM_THREADS=1 python -m benchmarks.language.fit_relation_sharpness [--seeds 100-111] [--tours DIR]``
→ ``benchmarks/results/fit_relation_sharpness.json``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.language.common import allocentric_truth, referent_holds, referent_log_likelihood, simulated_tour
from benchmarks.provenance import write_results
from mapping.config import LanguageConfig, SemmapConfig
from mapping.io.sources import open_events
from mapping.io.truth import read_truth
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import MapperEvent, ReferentsScored

ROOT = Path(__file__).resolve().parents[2]

OUT = ROOT / "benchmarks" / "results" / "fit_relation_sharpness.json"
GRID = [0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0]
FLOOR_GRID = [0.0, 0.01, 0.03, 0.1, 0.2, 0.3]
SALIENCE_GRID: list[float | None] = [None, 5.0, 7.5, 10.0, 12.5, 15.0, 20.0, 30.0]


def record_tour(tour: Path, language: dict) -> list[dict]:
    truth = read_truth(tour / "truth.jsonl")
    lines = [json.loads(x) for x in (tour / "narration_truth.jsonl").read_text().splitlines() if x.strip()]
    latest: dict[tuple[int, str], dict] = {}
    mapper: SemanticGraphMapper | None = None

    def watch(ev: MapperEvent) -> None:  # every landmark assignment's scores of each allocentric clause
        if not isinstance(ev, ReferentsScored):
            return
        ln = allocentric_truth({"mapper": mapper, "key": ev.key}, lines)
        if ln is None:
            return
        p = mapper.particles[ev.particle]  # type: ignore[union-attr]
        ids = np.array(ev.regions)
        holds = referent_holds(mapper, truth, p, list(ev.regions), ln["referent"])
        keep = (ids != ev.current) if ev.exclude_current else np.ones(len(ids), bool)
        dist = np.linalg.norm(np.array(ev.centroids) - np.array(ev.viewer)[:2], axis=1)
        latest[(ev.particle, ev.key)] = {"relation": ev.relation, "weights": [c.weight for c in ev.combos],
                                         "scores": [list(c.scores) for c in ev.combos],
                                         "same": [list(c.never) for c in ev.combos],
                                         "keep": keep.tolist(), "holds": holds, "distance": dist.round(3).tolist()}

    # every particle grounded on its own, so each one's clauses are seen
    cfg = SemmapConfig().model_copy(update={"language": LanguageConfig(**{"dedupe_grounding": False, **language})})
    mapper = SemanticGraphMapper(cfg, observers=[watch])
    for event in open_events(tour):
        mapper.push(event)
    mapper.finish()
    return list(latest.values())


def log_likelihood(cases: list[dict], gamma: float, nu: float, rho: float, floor: float = 0.0,
                   salience: float | None = None) -> float:
    ll = []
    for c in cases:
        w = np.asarray(c["weights"])
        s = np.asarray(c["scores"])
        if s.size == 0 or w.sum() <= 0:
            continue
        s = np.where(np.asarray(c["same"], bool), 0.0, floor + (1.0 - floor) * s**gamma)
        phi = (w[:, None] * s).sum(axis=0) / w.sum() * np.asarray(c["keep"], float)
        if salience is not None:
            phi = phi * np.exp(-((np.asarray(c["distance"]) / salience) ** 2))
        v = referent_log_likelihood(phi, c["holds"], nu, rho)
        if v is not None:
            ll.append(v)
    return float(np.mean(ll)) if ll else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="100-111", help="first-last simulator seeds (not the benchmark's 0-19)")
    ap.add_argument("--tours", type=Path, default=None, help="keep the simulated tours here (reused when present)")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=JSON", help="LanguageConfig override")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--cases", type=Path, default=None, help="read the recorded clause groundings from this file "
                    "when it exists, else record them and write it")
    args = ap.parse_args()
    language = {k: json.loads(v) for k, v in (a.split("=", 1) for a in args.set)}
    lo, hi = (int(x) for x in args.seeds.split("-"))
    cfg = LanguageConfig(**language)
    rho, nu = cfg.allocentric_correspondence, cfg.unmapped_mass
    by_rel: dict[str, list[dict]] = defaultdict(list)
    if args.cases is not None and args.cases.exists():
        by_rel.update(json.loads(args.cases.read_text()))
    else:
        record(by_rel, lo, hi, args.tours, language)
        if args.cases is not None:
            args.cases.write_text(json.dumps(by_rel))
    fit(by_rel, args.out, lo, hi, language, rho, nu)


def record(by_rel: dict[str, list[dict]], lo: int, hi: int, tours: Path | None, language: dict) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(lo, hi + 1):
            tour = simulated_tour(tours or Path(tmp), seed)
            for c in record_tour(tour, language):
                by_rel[c["relation"]].append(c)
            print(f"seed {seed}: {sum(map(len, by_rel.values()))} clause groundings", flush=True)


def fit(by_rel: dict[str, list[dict]], out: Path, lo: int, hi: int, language: dict, rho: float, nu: float) -> None:
    fits = {}
    for rel, cases in sorted(by_rel.items()):
        table = {g: log_likelihood(cases, g, nu, rho) for g in GRID}
        best = max(table, key=lambda g: -np.inf if np.isnan(table[g]) else table[g])
        joint = {f"{g},{e}": log_likelihood(cases, g, nu, rho, e) for g in GRID for e in FLOOR_GRID}
        bj = max(joint, key=lambda k: -np.inf if np.isnan(joint[k]) else joint[k])
        fits[rel] = {"clause_groundings": len(cases), "referent_among_candidates": sum(any(c["holds"]) for c in cases),
                     "mean_log_likelihood": table, "best_gamma": best, "mean_log_likelihood_at_1": table[1.0],
                     "joint_gamma_floor": {"gamma": float(bj.split(",")[0]), "floor": float(bj.split(",")[1]),
                                           "mean_log_likelihood": joint[bj]}}
    # one salience radius σ for all relations, each at its fitted γ (LanguageConfig.referent_salience)
    n = sum(len(c) for c in by_rel.values())
    sal = {}
    for sigma in SALIENCE_GRID:
        total = 0.0
        for rel, cases in by_rel.items():
            v = log_likelihood(cases, fits[rel]["best_gamma"], nu, rho, salience=sigma)
            total += (0.0 if np.isnan(v) else v) * len(cases)
        sal["none" if sigma is None else str(sigma)] = total / n
    report = {"referent_salience": {"mean_log_likelihood": sal, "best": max(sal, key=lambda k: sal[k])},
              "seeds": [lo, hi], "language_overrides": language, "allocentric_correspondence": rho,
              "unmapped_mass": nu, "fits": fits, "relation_sharpness": {r: f["best_gamma"] for r, f in fits.items()},
              "relation_floor_joint": {r: f["joint_gamma_floor"] for r, f in fits.items()}}
    out.parent.mkdir(parents=True, exist_ok=True)
    write_results(out, report)
    print(json.dumps(report["relation_sharpness"]), json.dumps(report["referent_salience"]))
    for r, f in fits.items():
        print(r, f["clause_groundings"], {g: round(v, 3) for g, v in f["mean_log_likelihood"].items()},
              "joint", f["joint_gamma_floor"])


if __name__ == "__main__":
    main()
