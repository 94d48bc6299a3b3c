"""The submap tests of closure verification (mapping/filter/closure_submaps.py) on *true* relations of a real log,
and on the look-alikes of the twin-room world, in one report.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.submap_noise [--log aces] [--every 25] [--offsets 1,3,8]
        [--modes share,runs] [--run 1.0] [--misses 3] [--twin] [--out benchmarks/results/closure_submap_noise]

Maps the log with one particle (the registered odometry chain is all the tests read), then, for every
``every``-th node n and each offset k, verifies the closure "node n+k at its chain pose in node n's frame": the
true relation, with the chain's own geometry, so every refusal is a false one. Reports per offset the median and
the worst of the submap score, the chain, the ambiguity ratio (second peak / peak), the free-space conflict
(share), the worst scan's conflict (share) and the longest contradicting runs (metres, of the submaps and of one
scan), beside the thresholds of the closures section, for each conflict mode of ``--modes`` (``runs`` with
``closures.conflict_run = --run`` and ``closures.free_misses = --misses``).

``--twin`` adds the other side: the twin-room world of tests/semantic_graph/loop_worlds.py (two identical rooms at
the two ends of a corridor), mapped with one particle; every node of room B's first pass inside the room is
verified on its twin in room A at the look-alike pose (every acceptance is a false one), and room B's last node on
its first pass (the true revisit, which must pass).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np

from benchmarks.data import data_root
from benchmarks.provenance import write_results
from mapping.config import ClosureConfig, ParticleConfig, SemmapConfig
from mapping.filter.closure_submaps import SubmapVerdict, SubmapVerifier
from mapping.filter.node_store import NodeStore
from mapping.geometry import between, compose
from mapping.pipeline import map_path
from mapping.semantic_graph import SemanticGraphMapper

ROOT = Path(__file__).resolve().parents[2]
LOGS = {"aces": "rosbag/aces.sort.bag", "intel": "rosbag/intel.sort.bag", "fr079": "rosbag/fr079.sort.bag"}
FIELDS = ("score", "chain", "ambiguity", "conflict", "node_conflict", "run", "node_run")


def _values(v: SubmapVerdict) -> tuple[float, ...]:
    return (v.score, v.chain, v.second / max(v.peak, 1e-9), v.conflict, v.node_conflict, v.run, v.node_run)


def _summary(verdicts: list[SubmapVerdict]) -> dict:
    a = np.array([_values(v) for v in verdicts])
    worst = [a[:, 0].min(), a[:, 1].min(), *a[:, 2:].max(axis=0)]
    best = [a[:, 0].max(), a[:, 1].max(), *a[:, 2:].min(axis=0)]
    return {"pairs": len(verdicts), "refused": sum(not v.accepted for v in verdicts),
            "median": dict(zip(FIELDS, np.median(a, axis=0).round(3).tolist())),
            "worst": dict(zip(FIELDS, np.round(worst, 3).tolist())),
            "best": dict(zip(FIELDS, np.round(best, 3).tolist()))}


def _configs(modes: list[str], run: float, misses: int) -> dict[str, SemmapConfig]:
    out = {}
    for mode in modes:
        extra = {"conflict_run": run, "free_misses": misses} if mode == "runs" else {}
        closures = ClosureConfig(submap_fitness=0.5, conflict_mode=mode, **extra)
        out[mode] = SemmapConfig(particles=ParticleConfig(count=1, seed=0), closures=closures)
    return out


def _limits(cfg: SemmapConfig) -> dict:
    t = cfg.closures
    if t.conflict_mode == "runs":
        return {"score": t.submap_fitness, "chain": t.chain_nodes, "ambiguity": t.ambiguity_ratio,
                "run": t.conflict_run, "node_run": t.conflict_run, "free_misses": t.free_misses}
    return {"score": t.submap_fitness, "chain": t.chain_nodes, "ambiguity": t.ambiguity_ratio,
            "conflict": t.conflict_max, "node_conflict": t.node_conflict_max}


def true_relations(store: NodeStore, cfg: SemmapConfig, offsets: list[int], every: int) -> list[dict]:
    """Per offset k the summary of the verdicts "node n+k at its chain pose in node n's frame"."""
    verifier = SubmapVerifier(cfg, store)
    rows = []
    for k in offsets:
        verdicts = []
        for n in range(20, len(store.nodes) - 20 - k, every):
            rel = np.zeros(3)
            for m in range(n + 1, n + k + 1):
                rel = compose(rel, store.odometry_edge(m)[0])
            verdicts.append(verifier.verify(n, n + k, rel, 2.0))
        rows.append({"case": f"true, k = {k}", **_summary(verdicts)})
    return rows


def _load(name: str) -> ModuleType:
    """A helper module of tests/semantic_graph, loaded from its file (the tests folder is not a package, and the
    benchmarks edit no ``sys.path``); registered so the helpers' own imports of each other resolve."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "tests" / "semantic_graph" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def twin_cases(cfg: SemmapConfig) -> list[dict]:
    """The look-alikes of the twin-room world (each of room B's first-pass nodes inside the room on its twin in
    room A) and the true revisit of room B (its last node on its first pass), as the tests build them."""
    two_room, loops = _load("two_room_world"), _load("loop_worlds")
    events, t, truth = two_room.drive(loops.twin_rooms(), loops.twin_path())
    mapper = SemanticGraphMapper(cfg).run(events)
    at = truth[np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)]
    verifier = SubmapVerifier(cfg, mapper.evidence.store)
    b = loops.TWIN_B
    in_b = np.flatnonzero(at[:, 0] > b)
    first, last = int(in_b[0]), int(in_b[-1])
    ref = first + int(np.argmin(np.hypot(*(at[first : last - 5, :2] - at[last, :2]).T)))
    true = verifier.verify(ref, last, between(at[ref], at[last]), 2.0)
    first_pass = in_b[in_b < ref + 10]
    inside = [int(n) for n in first_pass if at[n, 1] < 5.0]
    looks = []
    for n in inside:
        twin = int(np.argmin(np.hypot(*(at[:first, :2] - (at[n, :2] - [b, 0.0])).T)))
        looks.append(verifier.verify(twin, n, between(at[twin] + [b, 0.0, 0.0], at[n]), 2.0))
    return [{"case": "twin look-alikes (must be refused)", **_summary(looks)},
            {"case": "twin true revisit (must pass)", **_summary([true])}]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--log", default="aces", choices=sorted(LOGS))
    ap.add_argument("--every", type=int, default=25)
    ap.add_argument("--offsets", default="1,3,8")
    ap.add_argument("--modes", default="share", help="comma-separated closures.conflict_mode values to compare")
    ap.add_argument("--run", type=float, default=ClosureConfig().conflict_run)
    ap.add_argument("--misses", type=int, default=ClosureConfig().free_misses)
    ap.add_argument("--twin", action="store_true", help="also the twin-room world's look-alikes and true revisit")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "closure_submap_noise"))
    args = ap.parse_args()
    configs = _configs(args.modes.split(","), args.run, args.misses)
    first = next(iter(configs.values()))
    mapper, _ = map_path(data_root() / "carmen_slam_benchmark" / LOGS[args.log], config=first)
    store = mapper.evidence.store
    offsets = [int(v) for v in args.offsets.split(",")]
    results = []
    for mode, cfg in configs.items():
        rows = true_relations(store, cfg, offsets, args.every)
        if args.twin:
            rows += twin_cases(cfg)
        results.append({"mode": mode, "limits": _limits(cfg), "rows": rows})
    out = Path(args.out)
    write_results(out.with_suffix(".json"), {"log": args.log, "nodes": len(store.nodes), "every": args.every,
                                             "results": results})
    lines = [f"# Submap tests on true relations of {args.log} ({len(store.nodes)} nodes, every {args.every}th node)"
             + (" and on the twin-room world" if args.twin else ""), "",
             "Cells are median / worst (the worst for the case: lowest score and chain, highest of the rest; for the "
             "twin look-alikes, which must be refused, the best is given after the worst).", ""]
    for res in results:
        lim = res["limits"]
        lines += [f"## conflict mode `{res['mode']}` (limits: "
                  + ", ".join(f"{k} {v}" for k, v in lim.items()) + ")", "",
                  "| case | pairs | refused | " + " | ".join(FIELDS) + " |", "|---|---|---|" + "---|" * len(FIELDS)]
        for r in res["rows"]:
            look = r["case"].startswith("twin look")
            cells = " | ".join(f"{r['median'][f]} / {r['worst'][f]}" + (f" / {r['best'][f]}" if look else "")
                               for f in FIELDS)
            lines.append(f"| {r['case']} | {r['pairs']} | {r['refused']} | {cells} |")
        lines.append("")
    write_results(out.with_suffix(".md"), "\n".join(lines))


if __name__ == "__main__":
    main()
