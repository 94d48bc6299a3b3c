"""Same-place questions answered over all particles against the ML particle alone, on simulated tours (issue 20).

For every tour (a generated floor × a seed, the simulator's default guided tour) the filter maps the tour and each
question "do nodes a and b lie in one region?" is asked where the truth is clear:

- *revisit pairs*: a and b stand less than ``--near`` m apart in the same true region during different visits to
  it (the robot is back where it was: a missed closure or merge makes the ML particle answer "no");
- *neighbour pairs*: a and b stand in different true regions less than ``--near`` m apart (a wrong merge makes the
  ML particle answer "yes").

The ML particle's probability of the true answer is 0 or 1; over all particles it is Σ_i w_i [particle i answers
truly] (:meth:`mapping.uncertainty.ParticleBelief.same_region`, computed for all pairs at once here). Reported per
tour: the pairs the ML particle gets wrong, how many of them get more probability over all particles (> 1e-9, past
round-off), the mean
probability they get, the pairs the ML particle gets right that lose probability (< 1), and the Brier score of both
answers over all questions.

    python -m benchmarks.mapping.belief_vs_ml                      # gen:0-4 x seeds 0-2, 10 particles
    python -m benchmarks.mapping.belief_vs_ml --floors 0,1 --seeds 0 --particles 5 --out /tmp/x

Writes benchmarks/results/belief_vs_ml.{json,md}.
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from benchmarks.cli import int_ranges
from benchmarks.provenance import write_results
from mapping.config import ParticleConfig, SemmapConfig, SimulationConfig
from mapping.evaluation.node_truth import node_truth
from mapping.io.truth import Truth
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper
from mapping.simulation.generated_floor import generated_floor
from mapping.simulation.simulator import simulate_tour

ROOT = Path(__file__).resolve().parents[2]
DIGEST = "sha256:" + "0" * 64
GAIN = 1e-9  # "more probability" than 0 (or less than 1) beyond the round-off of a weighted sum of ones


def questions(true_regions: list[str], true_xy: np.ndarray, near: float) -> tuple[np.ndarray, np.ndarray]:
    """``(pairs (Q, 2) of node indices, truth (Q,) bool "same region")``: revisit pairs and neighbour pairs."""
    g = np.asarray(true_regions)
    visit = np.cumsum(np.r_[0, (g[1:] != g[:-1]).astype(int)])  # runs of consecutive nodes in one true region
    a, b = np.triu_indices(len(g), k=1)
    same_room, other_visit = g[a] == g[b], visit[a] != visit[b]
    close = np.hypot(*(true_xy[a] - true_xy[b]).T) < near
    revisit = same_room & other_visit & close
    neighbour = ~same_room & close
    keep = revisit | neighbour
    return np.column_stack([a[keep], b[keep]]), revisit[keep]


def run_one(job: tuple[int, int, int, float]) -> dict[str, object]:
    floor, seed, particles, near = job
    tour = simulate_tour(generated_floor(seed=floor), config=SimulationConfig(), rng=np.random.default_rng(seed))
    cfg = SemmapConfig(particles=ParticleConfig(count=particles, seed=seed))
    t0 = time.perf_counter()
    mapper = SemanticGraphMapper(cfg).run(tour.events)
    seconds = time.perf_counter() - t0
    doc = semantic_map(mapper, input_digest=DIGEST)
    nt = node_truth(doc, Truth(tour.truth))
    order = np.asarray(nt.node_ids)
    pairs, truth = questions(nt.true_regions, nt.true_poses[:, :2], near)
    pairs = order[pairs]  # node ids
    belief = mapper.belief()
    regions = np.array([p.topology.region_of for p in belief.particles])  # (P, N)
    same = regions[:, pairs[:, 0]] == regions[:, pairs[:, 1]]  # (P, Q)
    p_same_all = np.clip(belief.weights @ same, 0.0, 1.0)
    ml_row = next(i for i, p in enumerate(belief.particles) if p is belief.ml)
    p_true_ml = np.where(truth, same[ml_row], ~same[ml_row]).astype(float)
    p_true_all = np.where(truth, p_same_all, 1.0 - p_same_all)
    wrong = p_true_ml == 0.0
    right = ~wrong
    distinct = len(belief.groups())
    row: dict[str, object] = {
        "floor": f"gen:{floor}", "seed": seed, "nodes": len(mapper.nodes), "particles": particles,
        "distinct_topologies": distinct, "questions": int(len(truth)), "revisit_pairs": int(truth.sum()),
        "neighbour_pairs": int((~truth).sum()), "ml_wrong": int(wrong.sum()),
        "ml_wrong_revisit": int((wrong & truth).sum()), "ml_wrong_neighbour": int((wrong & ~truth).sum()),
        "wrong_gain": int((p_true_all[wrong] > GAIN).sum()),
        "wrong_majority": int((p_true_all[wrong] > 0.5).sum()),
        "wrong_mean_p_all": float(p_true_all[wrong].mean()) if wrong.any() else None,
        "right_loss": int((p_true_all[right] < 1 - GAIN).sum()),
        "right_mean_p_all": float(p_true_all[right].mean()) if right.any() else None,
        "brier_ml": float(np.mean((1 - p_true_ml) ** 2)) if len(truth) else None,
        "brier_all": float(np.mean((1 - p_true_all) ** 2)) if len(truth) else None,
        "seconds": round(seconds, 1),
    }  # fmt: skip
    return row


def _fmt(v: object) -> str:
    return "–" if v is None else f"{v:.3f}" if isinstance(v, float) else str(v)


def markdown(rows: list[dict[str, object]], args: argparse.Namespace) -> str:
    wrong = sum(int(r["ml_wrong"]) for r in rows)  # type: ignore[call-overload]
    gain = sum(int(r["wrong_gain"]) for r in rows)  # type: ignore[call-overload]
    majority = sum(int(r["wrong_majority"]) for r in rows)  # type: ignore[call-overload]
    right = sum(int(r["questions"]) - int(r["ml_wrong"]) for r in rows)  # type: ignore[call-overload]
    loss = sum(int(r["right_loss"]) for r in rows)  # type: ignore[call-overload]
    tours_wrong = [r for r in rows if int(r["ml_wrong"])]  # type: ignore[call-overload]
    tours_gain = [r for r in tours_wrong if int(r["wrong_gain"])]  # type: ignore[call-overload]
    brier_ml = np.mean([r["brier_ml"] for r in rows if r["brier_ml"] is not None])
    brier_all = np.mean([r["brier_all"] for r in rows if r["brier_all"] is not None])
    lines = [
        "# Same-place questions over all particles vs the ML particle",
        "",
        f"Generated floors {args.floors} × seeds {args.seeds}, {args.particles} particles, the simulator's default tour; "
        f"questions: revisit pairs (same true region, different visits) and neighbour pairs (different true "
        f"regions), both < {args.near:g} m apart in truth. The ML particle gives the true answer probability 0 or 1; over all particles it "
        "is the weighted share of particles answering truly.",
        "",
        f"- Tours whose ML particle is wrong about some pair: {len(tours_wrong)} of {len(rows)}; in "
        f"{len(tours_gain)} of them some of those pairs get more probability over all particles.",
        f"- Pairs the ML particle gets wrong: {wrong}; the true answer gets more probability over all particles for "
        f"{gain} ({100 * gain / wrong:.1f} %), and more than 1/2 for {majority} ({100 * majority / wrong:.1f} %)." if wrong else "- The ML particle gets no pair wrong.",
        f"- Pairs the ML particle gets right: {right}; {loss} of them ({100 * loss / max(right, 1):.1f} %) get less "
        "than probability 1 over all particles (the price).",
        f"- Brier score over all questions (mean over tours): ML {brier_ml:.4f}, all particles {brier_all:.4f}.",
        "",
        "| floor | seed | nodes | distinct topologies | questions (revisit / neighbour) | ML wrong (revisit / neighbour) "
        "| wrong with more p over all (> 1/2) | mean p(true) on ML-wrong | ML-right with p < 1 | mean p(true) on ML-right "
        "| Brier ML | Brier all | s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['floor']} | {r['seed']} | {r['nodes']} | {r['distinct_topologies']} | {r['questions']} "
            f"({r['revisit_pairs']} / {r['neighbour_pairs']}) | {r['ml_wrong']} ({r['ml_wrong_revisit']} / "
            f"{r['ml_wrong_neighbour']}) | {r['wrong_gain']} ({r['wrong_majority']}) | {_fmt(r['wrong_mean_p_all'])} | {r['right_loss']} | "
            f"{_fmt(r['right_mean_p_all'])} | {_fmt(r['brier_ml'])} | {_fmt(r['brier_all'])} | {r['seconds']} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--floors", default="0-4", help="generated floor seeds, e.g. 0-4 or 0,2")
    ap.add_argument("--seeds", default="0-2", help="tour and filter seeds")
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--near", type=float, default=2.0, help="m; neighbour pairs are closer than this in truth")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "belief_vs_ml")
    args = ap.parse_args()
    jobs = [(f, s, args.particles, args.near) for f in int_ranges(args.floors) for s in int_ranges(args.seeds)]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        rows = list(pool.map(run_one, jobs))
    payload = {"floors": args.floors, "seeds": args.seeds, "particles": args.particles, "near": args.near, "tours": rows}
    write_results(args.out.with_suffix(".json"), payload)
    write_results(args.out.with_suffix(".md"), markdown(rows, args))
    print(markdown(rows, args))


if __name__ == "__main__":
    main()
