"""Why do some simulated tours have a large topological error? Every erroneous close pair, by cause.

For each (floor, seed) tour of benchmarks/mapping_quality.py (the same tour and configuration, 10 particles)
whose ML particle has a topological error above ``--threshold``, the mapper is run again with its proposal
rounds recorded by a mapper observer (mapping/trace.py; an observer changes no map). Each particle has the log of
its lineage (a resampled copy starts with its parent's), so the ML particle's log is the history of the map that is
scored.

An erroneous close pair (a, b), a < b (true positions < 1 m apart, map regions more than one hop apart) is
classified by the first cause that applies, looking at every proposal round of the ML lineage in which a
region holding one of the two nodes proposed edges while the other node existed:

* ``undone_split``: the two nodes were once in one region, or in regions joined by an accepted edge, and a
  later bisection parted them (an accepted edge stays with the region id that keeps its nodes);
* ``match_failed``: an edge between their regions was sampled and scan-matched, and the match was rejected
  (the verdict's reasons are counted);
* ``truncated``: it was drawn but beyond ``max_edge_proposals``;
* ``not_drawn``: it was a candidate (within ``edge_radius``) but not drawn (the largest p_x · p_s is kept);
* ``out_of_radius``: the other region was beyond ``edge_radius`` in the particle's estimate (metric error);
* ``adjacent_then``: the regions were adjacent at proposal time (so not proposed), and no longer at the end;
* ``no_round``: no proposal round ever had one of the two regions as R_i with the other available (the other
  was the current region, or no region holding a or b proposed after b existed).

Besides, each pair records whether its map regions are in different connected components, its true regions
(same place or across a true boundary), their categories, the time gap b - a in nodes (a revisit when
larger than ``REVISIT_GAP``), the two nodes' distance in the ML particle's final map, and in how many proposal
rounds the edge was a candidate.

    OMP_NUM_THREADS=1 .venv/bin/python -m benchmarks.mapping.topology_diagnostics
    ... --tours gen:2/1,lab_c_scan/0           # only these

Writes benchmarks/results/topology_diagnostics.{json,md}.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from benchmarks.cli import config_overrides
from benchmarks.mapping.quality import IPA_FLOORS, make_config, make_tour
from benchmarks.provenance import read_results
from mapping.evaluation.map_metrics import evaluate_map
from mapping.evaluation.node_truth import truth_region_edges
from mapping.evaluation.topology_metrics import close_pairs
from mapping.filter.particle import Particle
from mapping.io.truth import Truth
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import BisectionProposed, EdgesProposed, MapperEvent, MatchChecked, ProposalRoundDone, Resampled

ROOT = Path(__file__).resolve().parents[2]

REVISIT_GAP = 10  # nodes (about 10 m of path): a close pair further apart in time is a revisit
CAUSES = ["undone_split", "match_failed", "truncated", "not_drawn", "out_of_radius", "adjacent_then", "no_round"]

# -- instrumentation (a mapper observer; the map is unchanged) ------------------------------------------------------
class ProposalLog:
    """Per particle, the proposal rounds and accepted splits of its lineage (a resampled copy starts with its
    parent's log). Reads the topology of ``mapper`` (set before the first event) while it is called."""

    def __init__(self) -> None:
        self.mapper: SemanticGraphMapper | None = None
        self.logs: list[list[dict]] = []  # type: ignore[type-arg]
        self._open: dict[int, dict] = {}  # type: ignore[type-arg]  # particle -> its round in progress

    def of(self, p: Particle) -> list[dict]:  # type: ignore[type-arg]
        return self.logs[p.id]

    def __call__(self, ev: MapperEvent) -> None:
        assert self.mapper is not None
        if not self.logs:
            self.logs = [[] for _ in self.mapper.particles]
        if isinstance(ev, Resampled):
            self.logs = [list(self.logs[i]) for i in ev.parents]
            return
        if not isinstance(ev, (BisectionProposed, EdgesProposed, MatchChecked, ProposalRoundDone)):
            return
        topo = self.mapper.particles[ev.particle].topology
        if isinstance(ev, BisectionProposed):
            if ev.created is not None:
                self.logs[ev.particle].append({"kind": "split", "n": topo.n_nodes, "region": ev.region,
                                               "created": ev.created, "moved": tuple(topo.members[ev.created])})
        elif isinstance(ev, EdgesProposed):  # the round's start: nothing changed yet
            self._open[ev.particle] = {
                "kind": "connect", "n": topo.n_nodes, "ri": ev.region, "rc": ev.excluded,
                "pre": tuple(topo.region_of), "pre_adj": frozenset(topo.adjacency()), "probs": dict(ev.candidates),
                "drawn": list(ev.drawn), "sampled": list(ev.sampled), "matches": {},
                "accepted_pre": frozenset(topo.accepted),
            }  # fmt: skip
        elif isinstance(ev, MatchChecked):
            if ev.proposal == "edge":
                self._open[ev.particle]["matches"][ev.other] = (ev.converged, ev.reason, ev.fitness)
        else:
            rec = self._open.pop(ev.particle)
            rec["post"] = tuple(topo.region_of)
            rec["accepted_post"] = frozenset(topo.accepted)
            self.logs[ev.particle].append(rec)


# -- classification --------------------------------------------------------------------------------------------------
_REASON_KINDS = [("degenerate", "degenerate (corridor)"), ("no convergence", "no ICP convergence"),
                 ("rmse", "ICP rmse > max_rmse"), ("overlap fitness", "overlap fitness < region_match_fitness"),
                 ("only", "too little of the cloud over the other region")]


def _reason_key(reason: str) -> str:
    """The verdict's reasons by kind, without their numbers ("rmse 0.053 m > 0.050 m" -> "ICP rmse > max_rmse")."""
    kinds = {name for r in reason.split(";") for prefix, name in _REASON_KINDS if r.strip().startswith(prefix)}
    return " + ".join(sorted(kinds)) or reason


def classify_pair(a: int, b: int, log: list) -> tuple[str, dict[str, object]]:  # type: ignore[type-arg]
    info: dict[str, object] = {}
    joined_then_split = False
    sampled_fail: list[str] = []
    truncated = False
    best_p = 0.0
    out_of_radius = False
    adjacent_then = False
    rounds = 0  # proposal rounds in which the edge was a candidate (within edge_radius, not yet adjacent)
    for rec in log:
        if rec["kind"] != "connect" or rec["n"] <= b:
            continue
        pre, post = rec["pre"], rec["post"]
        for reg, acc in ((pre, rec["accepted_pre"]), (post, rec["accepted_post"])):
            ra, rb = reg[a], reg[b]
            if ra == rb or (min(ra, rb), max(ra, rb)) in acc:
                joined_then_split = True
        ri = rec["ri"]
        ra, rb = pre[a], pre[b]
        if ri not in (ra, rb) or ra == rb:
            continue
        rj = rb if ri == ra else ra
        if rj == rec["rc"]:
            continue
        if (min(ri, rj), max(ri, rj)) in rec["pre_adj"]:
            adjacent_then = True
            continue
        if rj in rec["probs"]:
            rounds += 1
        if rj in rec["matches"]:
            ok, reason, fitness = rec["matches"][rj]
            if not ok:
                sampled_fail.append(reason)
            continue
        if rj in rec["drawn"]:
            truncated = True
        elif rj in rec["probs"]:
            best_p = max(best_p, float(rec["probs"][rj]))
        else:
            out_of_radius = True
    info["rounds"] = rounds
    if joined_then_split:
        return "undone_split", info
    if sampled_fail:
        info["reasons"] = sampled_fail
        info["reason_kinds"] = sorted({_reason_key(r) for r in sampled_fail})
        return "match_failed", info
    if truncated:
        return "truncated", info
    if best_p > 0.0:
        info["max_p"] = round(best_p, 3)
        return "not_drawn", info
    if out_of_radius:
        return "out_of_radius", info
    if adjacent_then:
        return "adjacent_then", info
    return "no_round", info


def _components(topo) -> dict[int, int]:  # type: ignore[no-untyped-def]
    comp: dict[int, int] = {}
    for r in topo.members:
        if r in comp:
            continue
        for q in topo.hop_distances(r):
            comp[q] = r
    return comp


def diagnose(job: tuple) -> dict[str, object]:  # type: ignore[type-arg]
    floor_name, seed, particles, overrides = job
    tour = make_tour(floor_name, seed)
    truth = Truth(tour.truth)
    log = ProposalLog()
    mapper = SemanticGraphMapper(make_config("none", particles, seed, overrides), observers=[log])
    log.mapper = mapper
    mapper.run(tour.events)
    m = evaluate_map(semantic_map(mapper, input_digest="sha256:" + "0" * 64), truth)
    ml = mapper.ml_particle()
    topo = ml.topology
    recs = [truth.at(n.t) for n in mapper.nodes]
    xy = np.array([[r.x, r.y] for r in recs])
    pairs = close_pairs(xy, distance=1.0, include_consecutive=True)
    comp = _components(topo)
    hops_from: dict[int, dict[int, int]] = {}
    true_adj = {tuple(e) for e in truth_region_edges(truth)}
    bad = []
    for a, b in pairs.tolist():
        ra, rb = topo.region_of[a], topo.region_of[b]
        h = hops_from.setdefault(ra, topo.hop_distances(ra)).get(rb)
        if h is not None and h <= 1:
            continue
        cause, info = classify_pair(a, b, log.of(ml))
        ta, tb = recs[a], recs[b]
        place = "same true region" if ta.region == tb.region else (
            "adjacent true regions" if (min(ta.region, tb.region), max(ta.region, tb.region)) in true_adj
            else "non-adjacent true regions")
        bad.append({
            "a": a, "b": b, "map_regions": [ra, rb], "hops": h, "components_differ": comp[ra] != comp[rb],
            "cause": cause, **info, "true_regions": [ta.region, tb.region], "categories": [ta.category, tb.category],
            "place": place, "gap": b - a, "revisit": b - a > REVISIT_GAP,
            "map_distance": round(float(np.hypot(*(ml.est[a, :2] - ml.est[b, :2]))), 2),
        })
    err = len(bad) / max(len(pairs), 1)
    return {
        "floor": floor_name, "seed": seed, "nodes": len(mapper.nodes), "close_pairs": int(len(pairs)),
        "topological_error": round(err, 4), "topological_error_evaluate_map": round(m.topology.topological_error, 4),
        "S_c": round(m.topology.compactness, 4), "ceiling_S_c": round(m.ceiling.compactness, 4),
        "ml_regions": len(topo.members), "ml_edges_tried": ml.edges_tried, "ml_edges_accepted": ml.edges_accepted,
        "ml_merges": ml.merges, "bad_pairs": bad,
    }


def summarise(rows: list[dict[str, object]]) -> list[str]:
    lines = [
        "# Topological error by cause (ML particle, 10 particles)",
        "",
        "Tours of benchmarks/mapping_quality.py with topological error > threshold; every close pair whose map",
        "regions are more than one hop apart, classified by the first cause that applies along the ML lineage",
        "(benchmarks/mapping/topology_diagnostics.py docstring).",
        "",
        "| floor | seed | close pairs | topo err | bad pairs | " + " | ".join(CAUSES) + " | diff. comp. | revisit | "
        "across true boundary |",
        "|---|---|---|---|---|" + "---|" * len(CAUSES) + "---|---|---|",
    ]
    total: Counter[str] = Counter()
    reasons: Counter[str] = Counter()
    places: Counter[str] = Counter()
    cats: Counter[str] = Counter()
    regions: Counter[str] = Counter()
    drawn_p: list[float] = []
    n_bad = n_comp = n_rev = n_cross = 0
    for r in rows:
        bad = r["bad_pairs"]  # type: ignore[index]
        c = Counter(p["cause"] for p in bad)  # type: ignore[index]
        total.update(c)
        comp = sum(p["components_differ"] for p in bad)  # type: ignore[index]
        rev = sum(p["revisit"] for p in bad)  # type: ignore[index]
        cross = sum(p["place"] != "same true region" for p in bad)  # type: ignore[index]
        n_bad += len(bad)  # type: ignore[arg-type]
        n_comp += comp
        n_rev += rev
        n_cross += cross
        for p in bad:  # type: ignore[union-attr]
            places[p["place"]] += 1
            cats["/".join(sorted(set(p["categories"])))] += 1
            regions[f"{r['floor']}/{r['seed']}: " + " - ".join(sorted(set(p["true_regions"])))] += 1
            for k in p.get("reason_kinds", []):
                reasons[k] += 1
            if p["cause"] == "not_drawn":
                drawn_p.append(p["max_p"])
        lines.append(
            f"| {r['floor']} | {r['seed']} | {r['close_pairs']} | {100 * r['topological_error']:.1f}% | {len(bad)} | "  # type: ignore[arg-type]
            + " | ".join(str(c.get(k, 0)) for k in CAUSES) + f" | {comp} | {rev} | {cross} |"
        )
    lines.append(f"| all | | | | {n_bad} | " + " | ".join(str(total.get(k, 0)) for k in CAUSES)
                 + f" | {n_comp} | {n_rev} | {n_cross} |")
    # Bad pairs cluster: one missing edge between two map regions makes all their close pairs errors.
    links: dict[tuple[object, ...], str] = {}
    for r in rows:
        for p in r["bad_pairs"]:  # type: ignore[union-attr]
            links.setdefault((r["floor"], r["seed"], *sorted(p["map_regions"]), p["cause"]), p["cause"])
    per = Counter(links.values())
    n_rounds = Counter(min(int(p.get("rounds", 0)), 3) for r in rows for p in r["bad_pairs"])  # type: ignore[union-attr]
    lines += ["", f"Distinct (tour, map-region pair, cause) behind them: {len(links)}; "
              + ", ".join(f"{k} {per.get(k, 0)}" for k in CAUSES) + "."]
    lines += ["", "Proposal rounds in which a bad pair's edge was a candidate (pairs; 3 = three or more): "
              + ", ".join(f"{k}: {n_rounds[k]}" for k in sorted(n_rounds)) + "."]
    lines += ["", "Verdict reasons of the rejected matches (match_failed pairs; each pair counts each kind once):", ""]
    lines += [f"- {k}: {v}" for k, v in reasons.most_common()]
    if drawn_p:
        q = np.percentile(drawn_p, [0, 25, 50, 75, 100])
        lines += ["", "not_drawn pairs, largest p_x * p_s their edge ever had (min / quartiles / max): "
                  + " / ".join(f"{v:.3f}" for v in q)]
    dist = [p["map_distance"] for r in rows for p in r["bad_pairs"] if "map_distance" in p]  # type: ignore[union-attr]
    if dist:
        q = np.percentile(dist, [0, 25, 50, 75, 100])
        lines += ["", "Distance of a bad pair's two nodes in the ML particle's final map, m (min / quartiles / max; "
                  "true distance < 1 m): " + " / ".join(f"{v:.2f}" for v in q)]
        for cause in CAUSES:
            d = [p["map_distance"] for r in rows for p in r["bad_pairs"] if p["cause"] == cause]  # type: ignore[union-attr]
            if d:
                lines.append(f"- {cause}: {len(d)} pairs, median {np.median(d):.2f} m, {sum(v < 1.0 for v in d)} "
                             "under 1 m")
    lines += ["", "Where the bad pairs are:", ""]
    lines += [f"- {k}: {v}" for k, v in places.most_common()]
    lines += ["", "True categories of the two nodes:", ""]
    lines += [f"- {k}: {v}" for k, v in cats.most_common()]
    lines += ["", "True places with the most bad pairs:", ""]
    lines += [f"- {k}: {v}" for k, v in regions.most_common(15)]
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tours", default=None, help="comma-separated floor/seed (default: every tour over threshold "
                    "in benchmarks/results/mapping_quality.json)")
    ap.add_argument("--threshold", type=float, default=0.03)
    ap.add_argument("--particles", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="config overrides, as in benchmarks/mapping/quality.py (use with --out)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "topology_diagnostics"))
    ap.add_argument("--from-json", action="store_true", help="only rewrite OUT.md from OUT.json (no mapping)")
    args = ap.parse_args()
    out = Path(args.out)
    if args.from_json:
        rows = json.loads(out.with_suffix(".json").read_text())
        for r in rows:  # the kinds from the raw verdicts, so a new kind table applies to old runs
            for p in r["bad_pairs"]:
                if "reasons" in p:
                    p["reason_kinds"] = sorted({_reason_key(x) for x in p["reasons"]})
        out.with_suffix(".md").write_text("\n".join(summarise(rows)) + "\n")
        print("\n".join(summarise(rows)))
        return
    if args.tours:
        tours = [(t.rsplit("/", 1)[0], int(t.rsplit("/", 1)[1])) for t in args.tours.split(",")]
    else:
        rows = read_results(ROOT / "benchmarks" / "results" / "mapping_quality.json")
        known = {f"gen:{i}" for i in range(1, 6)} | set(IPA_FLOORS)
        tours = [(r["floor"], r["seed"]) for r in rows
                 if r["floor"] in known and r["method"]["topological_error"] > args.threshold]
    overrides = config_overrides(args.set)
    jobs = [(f, s, args.particles, overrides) for f, s in tours]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        rows = list(pool.map(diagnose, jobs))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(rows, indent=1) + "\n")
    lines = summarise(rows)
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
