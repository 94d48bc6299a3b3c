"""Belief-propagation cost per node: the incremental numpy layer against gtsam's discrete factor graph.

    OMP_NUM_THREADS=1 python -m benchmarks.mapping.bp_speed [--nodes 400] [--particles 10]

A synthetic stream like a tour's: per node, ``add_node``, one laser and one camera observation, the
current region's category and label marginals read back (as the mapper's edge prior does); a label
observation every 10 nodes and a region split every 20 (moving the older half). Two implementations:

- ``numpy``: :class:`mapping.semantics.FactorGraphSemantics` (cached sums, O(1) messages per node);
- ``gtsam``: the same region graph (C, Λ, one a_n per node, observation factors as unary factors after
  summing out l_n / λ_k, which is exact) rebuilt as a ``gtsam.DiscreteFactorGraph`` and solved with
  ``DiscreteMarginals`` whenever the region changes — gtsam has no incremental discrete solver.

Both give the same marginals (checked to 1e-9 on every read). Reported: µs per node summed over all
particles, and per particle. Writes ``benchmarks/results/bp_speed.{json,md}``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gtsam
import numpy as np

from benchmarks.provenance import write_results
from mapping.semantics import FactorGraphSemantics, default_semantic_model

ROOT = Path(__file__).resolve().parents[2]

RESULTS = ROOT / "benchmarks" / "results"


def stream(nodes: int, rng: np.random.Generator) -> list[tuple]:
    ops: list[tuple] = []
    region, members, next_region = 0, [], 1
    words = default_semantic_model().label_names
    for n in range(nodes):
        ops.append(("add", n, region))
        members.append(n)
        for src in ("laser", "camera"):
            q = rng.dirichlet(np.ones(3))
            ops.append(("app", n, src, dict(zip(("room", "hallway", "open_area"), q.tolist()))))
        if n % 10 == 9:
            ops.append(("label", n, str(rng.choice(words)), 0.8, f"u{n}"))
        if n % 20 == 19:
            moved = members[: len(members) // 2]
            ops.append(("split", region, next_region, moved))
            members = members[len(members) // 2:]
            next_region += 1
        ops.append(("read", region))
    return ops


class GtsamRegions:
    """Same model; each region's graph rebuilt and solved by gtsam when read after a change."""

    def __init__(self) -> None:
        m = default_semantic_model()
        self.m = m
        self.k, self.l, self.a = len(m.category_names), len(m.label_names), len(m.appearance_classes)
        self.region_of: dict[int, int] = {}
        self.node_ev: dict[int, np.ndarray] = {}
        self.node_lab: dict[int, list[np.ndarray]] = {}
        self.cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def apply(self, op: tuple) -> tuple[np.ndarray, np.ndarray] | None:
        kind = op[0]
        if kind == "add":
            self.region_of[op[1]] = op[2]
            self.cache.pop(op[2], None)
        elif kind == "app":
            q = np.array([op[3][c] for c in self.m.appearance_classes])
            e = self.m.confusion_table(op[2]) @ q
            self.node_ev[op[1]] = self.node_ev.get(op[1], np.ones(self.a)) * e
            self.cache.pop(self.region_of[op[1]], None)
        elif kind == "label":
            w = self.m.label_index(op[2])
            self.node_lab.setdefault(op[1], []).append(op[3] * self.m.cooccurrence[:, w] + (1 - op[3]) / self.l)
            self.cache.pop(self.region_of[op[1]], None)
        elif kind == "split":
            for n in op[3]:
                self.region_of[n] = op[2]
            self.cache.pop(op[1], None)
            self.cache.pop(op[2], None)
        elif kind == "read":
            if op[1] not in self.cache:
                self.cache[op[1]] = self.solve(op[1])
            return self.cache[op[1]]
        return None

    def solve(self, region: int) -> tuple[np.ndarray, np.ndarray]:
        g = gtsam.DiscreteFactorGraph()
        ck, lk = (0, self.k), (1, self.l)
        g.add(ck, self.m.prior.tolist())
        g.add([ck, lk], self.m.label_table.ravel().tolist())  # first key most significant
        nodes = [n for n, r in self.region_of.items() if r == region]
        for i, n in enumerate(nodes):
            ak = (2 + i, self.a)
            g.add([ck, ak], self.m.appearance_table.ravel().tolist())
            if n in self.node_ev:
                e = self.node_ev[n]
                g.add(ak, (e / e.sum()).tolist())
            for lm in self.node_lab.get(n, []):
                g.add(lk, lm.tolist())
        marg = gtsam.DiscreteMarginals(g)
        return np.asarray(marg.marginalProbabilities(ck)), np.asarray(marg.marginalProbabilities(lk))


def run_numpy(ops: list[tuple], particles: int) -> tuple[float, list]:
    layers = [FactorGraphSemantics() for _ in range(particles)]
    reads = []
    t0 = time.perf_counter()
    for op in ops:
        for s in layers:
            kind = op[0]
            if kind == "add":
                s.add_node(op[1], op[2])
            elif kind == "app":
                s.observe_appearance(op[1], op[2], op[3])
            elif kind == "label":
                s.observe_label(op[1], op[2], op[3], key=op[4])
            elif kind == "split":
                s.split(op[1], op[2], op[3])
            else:
                out = (s.category_distribution(op[1]), s.label_distribution(op[1]))
        if op[0] == "read":
            reads.append(out)
    return time.perf_counter() - t0, reads


def run_gtsam(ops: list[tuple], particles: int) -> tuple[float, list]:
    layers = [GtsamRegions() for _ in range(particles)]
    reads = []
    t0 = time.perf_counter()
    for op in ops:
        for s in layers:
            out = s.apply(op)
        if op[0] == "read":
            reads.append(out)
    return time.perf_counter() - t0, reads


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--nodes", type=int, default=400)
    ap.add_argument("--particles", type=int, default=10)
    args = ap.parse_args()
    ops = stream(args.nodes, np.random.default_rng(0))
    t_np, r_np = run_numpy(ops, args.particles)
    t_gt, r_gt = run_gtsam(ops, args.particles)
    err = max(max(np.abs(a[0] - b[0]).max(), np.abs(a[1] - b[1]).max()) for a, b in zip(r_np, r_gt))
    assert err < 1e-9, err
    # Copy cost (resampling): a copy of one layer holding the whole stream.
    layer = FactorGraphSemantics()
    for op in ops:
        if op[0] == "add":
            layer.add_node(op[1], op[2])
        elif op[0] == "app":
            layer.observe_appearance(op[1], op[2], op[3])
        elif op[0] == "split":
            layer.split(op[1], op[2], op[3])
    t0 = time.perf_counter()
    for _ in range(200):
        layer.copy()
    t_copy = (time.perf_counter() - t0) / 200
    res = {
        "nodes": args.nodes, "particles": args.particles, "max_marginal_difference": float(err),
        "numpy_us_per_node": 1e6 * t_np / args.nodes, "gtsam_us_per_node": 1e6 * t_gt / args.nodes,
        "numpy_us_per_node_per_particle": 1e6 * t_np / args.nodes / args.particles,
        "gtsam_us_per_node_per_particle": 1e6 * t_gt / args.nodes / args.particles,
        "copy_us_at_end": 1e6 * t_copy, "kept": "numpy" if t_np < t_gt else "gtsam",
    }
    write_results(RESULTS / "bp_speed.json", res, indent=1)
    md = [
        "# Semantic-layer BP cost per node", "",
        f"{args.nodes} nodes, {args.particles} particles; per node add + laser + camera observation + "
        "category/label read, a label every 10 nodes, a split every 20 (`benchmarks/mapping/bp_speed.py`). "
        f"Marginals agree to {err:.1e}.", "",
        "| implementation | µs per node (all particles) | µs per node per particle |", "|---|---|---|",
        f"| numpy, incremental (kept) | {res['numpy_us_per_node']:.0f} | {res['numpy_us_per_node_per_particle']:.1f} |",
        f"| gtsam DiscreteFactorGraph + DiscreteMarginals, rebuilt per change | {res['gtsam_us_per_node']:.0f} | "
        f"{res['gtsam_us_per_node_per_particle']:.1f} |", "",
        f"Copy of one layer after the whole stream (resampling): {res['copy_us_at_end']:.0f} µs.",
    ]
    write_results(RESULTS / "bp_speed.md", "\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
