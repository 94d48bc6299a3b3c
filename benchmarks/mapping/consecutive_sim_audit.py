"""The consecutive odometry edges of simulated tours against their truth, with the defaults and with config changes.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.consecutive_sim_audit [--tours gen:1:0,gen:3:0]
        [--set SECTION.FIELD=VALUE ...] [--out PATH]

For each tour of ``benchmarks.mapping.quality``'s set (``FLOOR:SEED``): the nodes are made once (the node builder
depends on odometry alone), then each arm's :class:`~mapping.filter.node_store.NodeStore` registers them in order
(defaults; the ``--set`` options together; each alone; default: issue 18's three consecutive-registration
options), and every edge is compared with the true relative pose of its two nodes. Per arm: edges that differ from
the defaults' edge, their error against truth before and after (median, 95th percentile, max; translation m and
heading deg), how many moved closer to / farther from truth, and the edges' sigmas (median). Tells whether an
option's consecutive matches are right on tours whose truth is known. Writes
benchmarks/results/consecutive_sim_audit.{json,md}.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from benchmarks.cli import config_overrides
from benchmarks.mapping.paired_speed import CONSEC
from benchmarks.mapping.quality import make_tour
from benchmarks.provenance import write_results

ROOT = Path(__file__).resolve().parents[2]


def edge_errors(edges: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(n, 2) translation error (m) and absolute heading error (deg) of relative poses ``edges`` against ``truth``."""
    d = edges - truth
    dth = np.degrees(np.abs((d[:, 2] + np.pi) % (2 * np.pi) - np.pi))
    return np.column_stack([np.hypot(d[:, 0], d[:, 1]), dth])


def tour_nodes(floor: str, seed: int):  # type: ignore[no-untyped-def]
    """The tour's nodes (one particle mapped: nodes do not depend on particles) and each node's true pose."""
    from mapping.config import ParticleConfig, SemmapConfig
    from mapping.io.truth import Truth
    from mapping.semantic_graph import SemanticGraphMapper

    tour = make_tour(floor, seed)
    mapper = SemanticGraphMapper(SemmapConfig(particles=ParticleConfig(count=1, seed=seed)))
    for ev in tour.events:
        mapper.push(ev)
    truth = Truth(tour.truth)
    poses = np.array([[r.x, r.y, r.theta] for r in (truth.at(n.t) for n in mapper.nodes)])
    return list(mapper.nodes), poses


def audit(nodes, poses: np.ndarray, named: dict[str, dict[str, object]]) -> dict[str, dict[str, object]]:  # type: ignore[no-untyped-def]
    """Per arm: the edges, their errors, and the comparison with the first arm (the defaults)."""
    from mapping.config import SemmapConfig
    from mapping.filter.node_store import NodeStore
    from mapping.geometry import between

    true_rel = np.array([between(poses[k - 1], poses[k]) for k in range(1, len(nodes))])
    edges: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name, overrides in named.items():
        store = NodeStore(SemmapConfig().with_overrides(overrides))
        for n in nodes:
            store.add_node(n)
        rel = np.array([store.odometry_edge(k)[0] for k in range(1, len(nodes))])
        sig = np.array([store.odometry_edge(k)[1] for k in range(1, len(nodes))])
        edges[name] = (rel, sig)
    base_rel = edges[next(iter(named))][0]
    base_err = edge_errors(base_rel, true_rel)
    out: dict[str, dict[str, object]] = {}
    for name, (rel, sig) in edges.items():
        err = edge_errors(rel, true_rel)
        changed = np.any(np.abs(rel - base_rel) > 1e-9, axis=1)
        closer = (err[:, 0] < base_err[:, 0] - 1e-4) & changed
        farther = (err[:, 0] > base_err[:, 0] + 1e-4) & changed

        def stats(e: np.ndarray) -> dict[str, float]:
            if not len(e):
                return {"median": 0.0, "p95": 0.0, "max": 0.0}
            return {"median": float(np.median(e)), "p95": float(np.percentile(e, 95)), "max": float(e.max())}

        out[name] = {
            "edges": int(len(rel)), "changed": int(changed.sum()), "closer": int(closer.sum()),
            "farther": int(farther.sum()),
            "trans_m": stats(err[:, 0]), "heading_deg": stats(err[:, 1]),
            "changed_trans_m_defaults": stats(base_err[changed, 0]), "changed_trans_m": stats(err[changed, 0]),
            "changed_heading_deg_defaults": stats(base_err[changed, 1]), "changed_heading_deg": stats(err[changed, 1]),
            "over_0p2m": int(np.sum(err[:, 0] > 0.2)), "over_5deg": int(np.sum(err[:, 1] > 5.0)),
            "sigma_median": [float(x) for x in np.median(sig, axis=0)],
            "sum_trans_err_m": float(err[:, 0].sum()), "sum_heading_err_deg": float(err[:, 1].sum()),
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tours", default="gen:1:0,gen:3:0", help="FLOOR:SEED,... of quality's tour set")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="the candidate's options (default: " + " ".join(CONSEC) + ")")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "consecutive_sim_audit"))
    args = ap.parse_args()
    sets = args.set or CONSEC
    named = {"defaults": {}, "candidate": config_overrides(sets)}
    if len(sets) > 1:
        named |= {s: config_overrides([s]) for s in sets}
    rows = []
    lines = ["# Consecutive odometry edges against truth on simulated tours", "",
             "| tour | arm | edges | changed | closer / farther | changed: trans err median m, defaults -> arm "
             "| p95 | max | changed: heading err median deg | max | edges > 0.2 m / > 5° | sum trans err m | "
             "sigma median x, y, θ |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for spec in args.tours.split(","):
        floor, _, seed = spec.rpartition(":")
        nodes, poses = tour_nodes(floor, int(seed))
        res = audit(nodes, poses, named)
        rows.append({"tour": spec, "arms": res})
        for name, r in res.items():
            a, b = r["changed_trans_m_defaults"], r["changed_trans_m"]
            h0, h1 = r["changed_heading_deg_defaults"], r["changed_heading_deg"]
            lines.append(
                f"| {spec} | {name} | {r['edges']} | {r['changed']} | {r['closer']} / {r['farther']} | "
                f"{a['median']:.3f} -> {b['median']:.3f} | {a['p95']:.3f} -> {b['p95']:.3f} | {a['max']:.3f} -> "  # type: ignore[index]
                f"{b['max']:.3f} | {h0['median']:.2f} -> {h1['median']:.2f} | {h0['max']:.2f} -> {h1['max']:.2f} | "  # type: ignore[index]
                f"{r['over_0p2m']} / {r['over_5deg']} | {r['sum_trans_err_m']:.2f} | "
                f"{', '.join(f'{x:.3f}' for x in r['sigma_median'])} |"  # type: ignore[attr-defined]
            )
            print(lines[-1], flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_results(out.with_suffix(".json"), {"arms": named, "tours": rows}, indent=1)
    write_results(out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
