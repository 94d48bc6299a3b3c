"""Fit ν (``LanguageConfig.unmapped_mass``), the relation mass kept for "the referent is not a mapped region".

The paper grounds allocentric language "under the assumption that it refers to concepts that exist in the
robot's representation" (§VI) and names reasoning about absent referents as future work. A guide does talk
about rooms the robot never entered ("the kitchen is down the hall"), so the referent prior keeps
P(none of the mapped regions) = 1 − ρ Σφ / (Σφ + ν). ν is a property of how guides talk, so it is
estimated like the paper's category→appearance factor: from annotated tours — here simulated tours of
floors that are NOT the benchmark's (seeds 100 and up; the benchmark uses 0-9).

For every allocentric clause grounded in every particle (the latest grounding of each utterance), the
relation scores φ over the candidate regions are recorded together with which candidates hold the true
referent (majority of their nodes) or that none does; ν maximises the mean log-probability of the truth,
log(ρ Σ_{f ∋ referent} φ_f / (Σφ + ν)) or log(1 − ρ Σφ / (Σφ + ν)), over a grid.

Also reported: the joint maximum over (ν, ρ) with ρ = ``allocentric_correspondence`` on ``RHO_GRID`` (ρ is then
P(the guide means a mapped region | the relation fits all of them perfectly), the paper's 0.8 unstated for
allocentric clauses).

Run: ``OMP_NUM_THREADS=1 python -m benchmarks.language.fit_unmapped_mass [--seeds 100-107] [--tours DIR]``
→ ``benchmarks/results/fit_unmapped_mass.json``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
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

OUT = ROOT / "benchmarks" / "results" / "fit_unmapped_mass.json"
GRID = [0.0, 0.05, 0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0]
RHO_GRID = [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]


def record_tour(tour: Path) -> list[dict]:
    """(φ over candidates, which candidates hold the referent) for the latest grounding of each clause."""
    truth = read_truth(tour / "truth.jsonl")
    lines = [json.loads(x) for x in (tour / "narration_truth.jsonl").read_text().splitlines() if x.strip()]
    latest: dict[tuple[int, str], dict] = {}
    mapper: SemanticGraphMapper | None = None

    def watch(ev: MapperEvent) -> None:  # the relation scores of each allocentric clause, in every particle
        if not isinstance(ev, ReferentsScored):
            return
        ln = allocentric_truth({"mapper": mapper, "key": ev.key}, lines)
        if ln is None:
            return
        p = mapper.particles[ev.particle]  # type: ignore[union-attr]
        holds = referent_holds(mapper, truth, p, list(ev.regions), ln["referent"])
        latest[(ev.particle, ev.key)] = {"phi": list(ev.phi), "holds": holds, "relation": ev.relation,
                                         "frame": ln["frame"]}

    # every particle grounded on its own, so each one's clauses are seen
    cfg = SemmapConfig().model_copy(update={"language": LanguageConfig(dedupe_grounding=False)})
    mapper = SemanticGraphMapper(cfg, observers=[watch])
    for event in open_events(tour):
        mapper.push(event)
    mapper.finish()
    return list(latest.values())


def log_likelihood(cases: list[dict], nu: float, rho: float) -> float:
    ll = []
    for c in cases:
        v = referent_log_likelihood(c["phi"], c["holds"], nu, rho)
        if v is not None:
            ll.append(v)
    return float(np.mean(ll))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="100-107", help="first-last simulator seeds (not the benchmark's 0-9)")
    ap.add_argument("--tours", type=Path, default=None, help="keep the simulated tours here (reused when present)")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    lo, hi = (int(x) for x in args.seeds.split("-"))
    rho = LanguageConfig().allocentric_correspondence
    cases: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(lo, hi + 1):
            tour = simulated_tour(args.tours or Path(tmp), seed)
            cases += record_tour(tour)
            print(f"seed {seed}: {len(cases)} clause groundings", flush=True)
    table = {nu: log_likelihood(cases, nu, rho) for nu in GRID}
    best = max(table, key=table.get)
    mapped = sum(any(c["holds"]) for c in cases)
    joint = {f"{nu},{r}": log_likelihood(cases, nu, r) for nu in GRID for r in RHO_GRID}
    best_joint = max(joint, key=joint.get)
    report = {"seeds": [lo, hi], "clause_groundings": len(cases), "referent_among_candidates": mapped,
              "allocentric_correspondence": rho, "mean_log_likelihood": table, "best_unmapped_mass": best,
              "joint_mean_log_likelihood": joint,
              "best_joint": {"unmapped_mass": float(best_joint.split(",")[0]),
                             "allocentric_correspondence": float(best_joint.split(",")[1]),
                             "mean_log_likelihood": joint[best_joint]}}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_results(args.out, report)
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
