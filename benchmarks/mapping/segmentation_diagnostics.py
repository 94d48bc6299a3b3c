"""Why do rooms the robot entered get no region of their own? Each case, by cause, along the ML particle's lineage.

The cases are the 17 rooms of the language benchmark's simulated tours (``semmap simulate --seed S``, seeds 0-19
and 100-119, kept in ``--tours DIR``/tourS and simulated when absent) whose nodes all end in a corridor's (or another
room's) region of the maximum-likelihood particle (``CASES`` below; the list of
benchmarks/language/diagnostics.py's referents without a region of their own). Each tour is mapped as
benchmarks/language/grounding.py does (``SemmapConfig()``: 10 particles, language on) with the bisection
and merge steps recorded by a mapper observer (mapping/trace.py; a per-particle log that follows each lineage through
resampling, as in benchmarks/mapping/topology_diagnostics.py), and the script checks that the observed run's map
equals a plain run's (ML particle's regions, accepted edges, pose estimates, cumulative weights).

Every eq. 6 proposal (mapping.trace.BisectionProposed) on a region holding room nodes is logged with its
segment, Nc, P(split) = 1/(1+alpha Nc^3) and outcome (``accepted`` / ``rejected`` by the eq. 6 draw /
``small_side`` below ``min_region_nodes``). A side of a proposal *isolates* the room when it holds at least
half of the room's nodes existing then and at least half of the side is room nodes. The room *has a region of
its own* at a moment when one region holds at least half its existing nodes with a room share of at least
half. The cause is the first that applies:

* ``never_cut``: no proposal ever had a side isolating the room;
* ``cut_rejected``: some did, none was accepted (``small_side`` ones are counted apart in the record);
* ``merged_back``: one was accepted, and the room last lost its own region in a merge (the merge test, §IV-A.3);
* ``split_elsewhere``: it last lost it in a later bisection that put its nodes with corridor nodes;
* ``diluted``: it last lost it as the robot walked on: nodes of the next place were appended to the room's
  region (the current region) and no later accepted cut took them off again (``isolating_after_last_loss``
  counts the exit cuts proposed after that, by outcome).

A merge that ends the room's own region is recorded with the regions joined, their sizes, the test that joined
them (``adjacent``: merge_adjacent_overlap on a region already adjacent; ``accepted_edge``: merge_overlap on one
connected by an edge accepted in that round) and whether it was the end-of-tour round (``finish``).

Per room it also records: its visits (runs of consecutive nodes) and nodes per visit; the Nc of the cut
{room nodes} vs {rest} of the ML region holding most of them at the end, with the similarity the mapper used
(mapping/filter/similarity.py ``overlap``: co-visibility by default, values cached when the mapper computed them,
the pairs it never computed taken from the ML particle's final estimate; ``fresh_pairs`` counts them), eq. 6
for it, and the spectral bisection's own choice on that region (Nc, room share of its sides); the best
room-vs-rest Nc over the proposals whose region held most of the room's nodes then (at least two).

    OMP_NUM_THREADS=1 .venv/bin/python -m benchmarks.mapping.segmentation_diagnostics --tours-dir DIR
    ... --tours 0,110        # only the cases of these seeds
    ... --from-json          # only print the summary of the results file
    ... --set SECTION.FIELD=VALUE ...   # under a config change (both the plain and the observed run)

Writes benchmarks/results/segmentation_diagnostics.json and prints a summary table.
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np

from benchmarks.cli import config_overrides
from benchmarks.language.common import observed_map, simulated_tour
from benchmarks.provenance import read_results, write_results
from mapping.config import SemmapConfig
from mapping.filter.particle import Particle
from mapping.filter.regions import bisect, bisection_probability, ncut_value
from mapping.io.truth import read_truth
from mapping.pipeline import map_path
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import BisectionProposed, EdgesProposed, MapperEvent, ProposalRoundDone, RegionsMerged, Resampled

ROOT = Path(__file__).resolve().parents[2]

# (seed, true room id as in truth.jsonl ``region``): the 17 rooms entered but without a region of their own.
CASES = [(0, "R15"), (3, "R18"), (6, "R5"), (9, "R13"), (10, "R19"), (12, "R11"), (16, "R12"), (18, "R11"),
         (19, "R4"), (104, "R15"), (105, "R4"), (110, "R12"), (110, "R19"), (112, "R12"), (114, "R9"),
         (115, "R17"), (119, "R23")]
CAUSES = ["never_cut", "cut_rejected", "merged_back", "split_elsewhere", "diluted"]
SHORT_VISIT = 5  # nodes (about 5 m of path): a single visit this short is "a single short visit"


# -- instrumentation (a mapper observer; the map is unchanged) ------------------------------------------------------
class LineageLog:
    """Per particle, the bisection proposals and the merging proposal rounds of its lineage (a resampled copy starts
    with its parent's log). Reads the topology of ``mapper`` (set before the first event) while it is called."""

    def __init__(self) -> None:
        self.mapper: SemanticGraphMapper | None = None
        self.logs: list[list[dict]] = []  # type: ignore[type-arg]
        self._rounds: dict[int, tuple[tuple[int, ...], dict[int, int], bool, list[tuple[int, int, str]]]] = {}

    def of(self, p: Particle) -> list[dict]:  # type: ignore[type-arg]
        return self.logs[p.id]

    def __call__(self, ev: MapperEvent) -> None:
        assert self.mapper is not None
        if not self.logs:
            self.logs = [[] for _ in self.mapper.particles]
        if isinstance(ev, Resampled):
            self.logs = [list(self.logs[i]) for i in ev.parents]
            return
        if not isinstance(ev, (BisectionProposed, EdgesProposed, RegionsMerged, ProposalRoundDone)):
            return
        topo = self.mapper.particles[ev.particle].topology
        if isinstance(ev, BisectionProposed):
            post = tuple(topo.region_of)
            pre = post
            if ev.outcome == "accepted":  # the moved nodes were in ``region`` before the split
                moved = set(ev.moved)
                pre = tuple(ev.region if n in moved else r for n, r in enumerate(post))
            self.logs[ev.particle].append({
                "kind": "bisect", "n": len(pre), "region": ev.region, "members": ev.members, "moved": ev.moved,
                "ncut": ev.ncut, "prob": ev.probability, "outcome": ev.outcome, "pre": pre, "post": post,
            })  # fmt: skip
        elif isinstance(ev, EdgesProposed):  # the round's start: nothing changed yet
            sizes = {r: len(m) for r, m in topo.members.items()}
            self._rounds[ev.particle] = (tuple(topo.region_of), sizes, ev.at_finish, [])
        elif isinstance(ev, RegionsMerged) and ev.particle not in self._rounds:  # merge.uniform_hall, at the end
            pre = tuple(topo.region_of)  # emitted before the merge
            self.logs[ev.particle].append({
                "kind": "merge", "n": len(pre), "ri": ev.keep, "pre": pre,
                "post": tuple(ev.keep if r == ev.absorb else r for r in pre), "at_finish": True,
                "joined": [{"keep": ev.keep, "absorb": ev.absorb, "keep_size": len(topo.members[ev.keep]),
                            "absorb_size": len(topo.members[ev.absorb]), "test": ev.test}],
            })  # fmt: skip
        elif isinstance(ev, RegionsMerged):
            self._rounds[ev.particle][3].append((ev.keep, ev.absorb, ev.test))
        else:
            pre, sizes, at_finish, pairs = self._rounds.pop(ev.particle)
            if pairs:
                joined = [{"keep": k, "absorb": a, "keep_size": sizes.get(k), "absorb_size": sizes.get(a), "test": t}
                          for k, a, t in pairs]
                self.logs[ev.particle].append({"kind": "merge", "n": len(pre), "ri": ev.region, "pre": pre,
                                               "post": tuple(topo.region_of), "at_finish": at_finish,
                                               "joined": joined})


# -- analysis --------------------------------------------------------------------------------------------------------
def own_region(region_of: tuple[int, ...], room: set[int]) -> int | None:
    """The region that is the room's own in this assignment (module docstring), or None."""
    have = [n for n in room if n < len(region_of)]
    if not have:
        return None
    for g, k in Counter(region_of[n] for n in have).most_common():
        size = sum(1 for r in region_of if r == g)
        if k >= 0.5 * len(have) and k >= 0.5 * size:
            return g
    return None


def isolating_side(rec: dict, room: set[int]) -> str | None:
    """Which side of a proposal isolates the room ("moved" = the older side, R_i; "kept" = the newest node's)."""
    have = [n for n in room if n < rec["n"]]
    if not have:
        return None
    moved = set(rec["moved"])
    kept = set(rec["members"]) - moved
    for name, side in (("moved", moved), ("kept", kept)):
        k = len(side & room)
        if side and k >= 0.5 * len(have) and k >= 0.5 * len(side):
            return name
    return None


def similarity(mapper: SemanticGraphMapper, members: list[int], est: np.ndarray) -> tuple[np.ndarray, int]:
    """The bisection's similarity matrix of ``members`` as ``Similarity.bisection`` builds it (cached values
    where the mapper computed them; the others from ``est``) and how many pairs were not cached."""
    ev = mapper.evidence.similarity
    k = len(members)
    w = np.eye(k)
    fresh = 0
    for a in range(k):
        for b in range(a + 1, k):
            i, j = members[a], members[b]
            fresh += not ev.cached(i, j)
            w[a, b] = w[b, a] = ev.peek(i, j, est)
    return w, fresh


def runs(nodes: list[int]) -> list[list[int]]:
    out: list[list[int]] = []
    for n in sorted(nodes):
        if out and n == out[-1][-1] + 1:
            out[-1].append(n)
        else:
            out.append([n])
    return out


def _p6(nc: float, alpha: float) -> float:
    return round(bisection_probability(nc, alpha=alpha), 4)


def _finite(x: object) -> object:
    """JSON without Infinity: an impossible cut (a side empty) is written as null."""
    if isinstance(x, float) and not np.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite(v) for v in x]
    return x


def classify(room_id: str, room: set[int], node_true: list[str], node_cat: list[str], log: list,
             mapper: SemanticGraphMapper, ml: Particle) -> dict:  # type: ignore[type-arg]
    alpha = mapper.config.regions.alpha
    topo = ml.topology
    props = []
    for rec in log:
        if rec["kind"] != "bisect" or not room & set(rec["members"]):
            continue
        side = isolating_side(rec, room)
        members = list(rec["members"])
        # The room-vs-rest cut of this proposal's region, on the similarity the mapper used (all pairs cached).
        w, _ = similarity(mapper, members, ml.est)
        labels = np.array([n in room for n in members])
        nc_room = ncut_value(w, labels) if 0 < labels.sum() < len(labels) else float("inf")
        moved = set(rec["moved"])
        props.append({
            "n": rec["n"], "region": rec["region"], "size": len(members), "room_in_region": int(labels.sum()),
            "room_existing": sum(1 for x in room if x < rec["n"]),
            "room_moved": len(moved & room), "moved": len(moved), "ncut": round(rec["ncut"], 4),
            "prob": round(rec["prob"], 4), "outcome": rec["outcome"], "isolating": side,
            "ncut_room_vs_rest": round(nc_room, 4), "prob_room_vs_rest": _p6(nc_room, alpha),
        })
    # Ownership along the lineage: before and after every logged event, and at the end.
    events = []
    was = None
    for rec in log:
        a, b = own_region(rec["pre"], room), own_region(rec["post"], room)
        if a is None and was is not None:
            events.append({"n": rec["n"], "lost_by": "diluted"})
        if a is not None and b is None:
            ev = {"n": rec["n"], "lost_by": "merged_back" if rec["kind"] == "merge" else "split_elsewhere"}
            if rec["kind"] == "merge":
                ev.update(own_region=a, joined=rec["joined"], at_finish=rec["at_finish"])
            events.append(ev)
        if b is not None and a is None:
            events.append({"n": rec["n"], "gained_by": rec["kind"] if rec["kind"] == "merge" else "cut"})
        elif b is not None and was is None and a is not None:
            events.append({"n": rec["n"], "gained_by": "node additions"})
        was = b
    final_own = own_region(tuple(topo.region_of), room)
    if final_own is None and was is not None:
        events.append({"n": topo.n_nodes, "lost_by": "diluted"})
    iso = [q for q in props if q["isolating"]]
    lost_at = max((e["n"] for e in events if "lost_by" in e), default=None)
    iso_acc = [q for q in iso if q["outcome"] == "accepted"]
    losses = [e["lost_by"] for e in events if "lost_by" in e]
    if final_own is not None:
        cause = "has_own_region"
    elif not iso:
        cause = "never_cut"
    elif not iso_acc:
        cause = "cut_rejected"
    elif losses and losses[-1] == "merged_back":
        cause = "merged_back"
    elif losses and losses[-1] == "split_elsewhere":
        cause = "split_elsewhere"
    else:
        cause = "diluted"
    # The region(s) holding the room at the end, and the room-vs-rest cut of the main one.
    holding = Counter(topo.region_of[n] for n in room)
    held = []
    for g, k in holding.most_common():
        members = topo.members[g]
        held.append({"region": g, "share_of_room": round(k / len(room), 2), "size": len(members),
                     "purity": round(k / len(members), 2),
                     "majority_category": Counter(node_cat[n] for n in members).most_common(1)[0][0]})
    g = holding.most_common(1)[0][0]
    members = topo.members[g]
    w, fresh = similarity(mapper, members, ml.est)
    labels = np.array([n in room for n in members])
    nc = ncut_value(w, labels) if 0 < labels.sum() < len(labels) else float("inf")
    spectral = bisect(w)
    sp_side = set(np.array(members)[~spectral.labels].tolist())
    # The room's similarity inside and to the rest of its region (mean over pairs).
    ri = np.flatnonzero(labels)
    ro = np.flatnonzero(~labels)
    inner = float(w[np.ix_(ri, ri)][~np.eye(len(ri), dtype=bool)].mean()) if len(ri) > 1 else float("nan")
    across = float(w[np.ix_(ri, ro)].mean()) if len(ro) else float("nan")
    visits = runs(sorted(room))
    # The best room-vs-rest cut over proposals whose region held most of the room's nodes then (at least 2).
    best = min((q["ncut_room_vs_rest"] for q in props
                if q["room_in_region"] >= max(2, 0.5 * q["room_existing"]) and q["room_in_region"] < q["size"]),
               default=float("inf"))
    return {
        "room": room_id, "category": node_cat[min(room)], "nodes": len(room), "cause": cause,
        "visits": len(visits), "nodes_per_visit": [len(v) for v in visits], "visit_starts": [v[0] for v in visits],
        "single_short_visit": len(visits) == 1 and len(room) <= SHORT_VISIT,
        "held_by": held,
        "final_region_ncut_room_vs_rest": round(nc, 4), "final_region_prob_room_vs_rest": _p6(nc, alpha),
        "final_region_fresh_pairs": fresh,
        "final_region_similarity_room_inner_mean": round(inner, 3),
        "final_region_similarity_room_to_rest_mean": round(across, 3),
        "final_region_spectral_ncut": round(spectral.ncut, 4), "final_region_spectral_prob": _p6(spectral.ncut, alpha),
        "final_region_spectral_older_side": len(sp_side), "final_region_spectral_older_side_room": len(sp_side & room),
        "proposals_with_room": len(props), "isolating_proposals": len(iso),
        "isolating_by_outcome": dict(Counter(q["outcome"] for q in iso)),
        # Chance that the eq. 6 draws accept at least one of the isolating proposals the lineage made.
        "isolating_after_last_loss": dict(Counter(q["outcome"] for q in iso
                                                  if lost_at is not None and q["n"] >= lost_at)),
        "p_any_isolating_accepted": round(1.0 - float(np.prod([1.0 - q["prob"] for q in iso
                                                               if q["outcome"] != "small_side"])), 4),
        "best_proposal_ncut_room_vs_rest": round(best, 4), "best_proposal_prob_room_vs_rest": _p6(best, alpha),
        "ownership": events, "proposals": props,
    }


def _fingerprint(mapper: SemanticGraphMapper) -> dict:
    ml = mapper.ml_particle()
    return {"ml_id": ml.id, "region_of": list(ml.topology.region_of), "accepted": sorted(ml.topology.accepted),
            "est": ml.est.round(9).tolist(), "cumulative": [round(p.cumulative, 6) for p in mapper.particles]}


def diagnose(seed: int, rooms: list[str], tours: Path, config: SemmapConfig | None = None) -> dict:
    """The ``rooms`` of tour ``seed`` mapped under ``config`` (default: the defaults), classified as the module says."""
    config = config or SemmapConfig()
    tour = simulated_tour(tours, seed)
    truth = read_truth(tour / "truth.jsonl")
    plain, _ = map_path(tour, config=config)
    ref = _fingerprint(plain)
    del plain
    log = LineageLog()
    mapper, _ = observed_map(tour, config, log)
    same = _fingerprint(mapper) == ref
    ml = mapper.ml_particle()
    recs = [truth.at(n.t) for n in mapper.nodes]
    node_true = [r.region for r in recs]
    node_cat = [r.category for r in recs]
    out = []
    for room_id in rooms:
        room = {i for i, r in enumerate(node_true) if r == room_id}
        if not room:
            out.append({"room": room_id, "cause": "no_nodes"})
            continue
        out.append(classify(room_id, room, node_true, node_cat, log.of(ml), mapper, ml))
    return {"tour": f"tour{seed}", "seed": seed, "nodes": len(mapper.nodes), "same_map_as_plain_run": same,
            "ml_regions": len(ml.topology.members), "ml_log_events": len(log.of(ml)), "rooms": out}


def summarise(rows: list[dict]) -> list[str]:
    lines = ["| tour | room | category | nodes | visits (nodes each) | cause | isolating proposals (outcomes) | "
             "P(any accepted) | min room/rest Nc at proposals, P6 | end region size, purity | end Nc room/rest, P6 | "
             "end spectral Nc, P6 |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    causes: Counter[str] = Counter()
    done = [c for r in rows for c in r["rooms"] if "held_by" in c]
    for r in rows:
        for c in r["rooms"]:
            if "held_by" not in c:
                lines.append(f"| {r['tour']} | {c['room']} | | 0 | | {c['cause']} | | | | | | |")
                continue
            causes[c["cause"]] += 1
            h = c["held_by"][0]
            outs = ", ".join(f"{k} {v}" for k, v in sorted(c["isolating_by_outcome"].items())) or "-"
            lines.append(
                f"| {r['tour']} | {c['room']} | {c['category']} | {c['nodes']} | {c['visits']} "
                f"({'+'.join(map(str, c['nodes_per_visit']))}) | {c['cause']} | {c['isolating_proposals']} ({outs}) | "
                f"{c['p_any_isolating_accepted']:.2f} | {_f(c['best_proposal_ncut_room_vs_rest'])}, "
                f"{c['best_proposal_prob_room_vs_rest']:.3f} | {h['size']}, {h['purity']:.2f} | "
                f"{_f(c['final_region_ncut_room_vs_rest'])}, {c['final_region_prob_room_vs_rest']:.3f} | "
                f"{_f(c['final_region_spectral_ncut'])}, {c['final_region_spectral_prob']:.3f} |")
    lines += ["", "Causes: " + ", ".join(f"{k} {causes.get(k, 0)}" for k in CAUSES + ["has_own_region"]
                                         if causes.get(k, 0) or k in CAUSES)]
    if done:
        nc = [c["final_region_ncut_room_vs_rest"] for c in done if c["final_region_ncut_room_vs_rest"] is not None]
        pr = [c["final_region_prob_room_vs_rest"] for c in done]
        q = lambda v: " / ".join(f"{x:.3f}" for x in np.percentile(v, [0, 50, 100]))  # noqa: E731
        lines.append(f"End region, Nc of room vs rest (min / median / max): {q(nc)}; eq. 6 P: {q(pr)}")
        lines.append("P that the eq. 6 draws accept at least one isolating proposal of the ML lineage (min / median / "
                     f"max): {q([c['p_any_isolating_accepted'] for c in done])}")
        lines.append(f"Single visit: {sum(c['visits'] == 1 for c in done)} of {len(done)}; single visit of at most "
                     f"{SHORT_VISIT} nodes: {sum(c['single_short_visit'] for c in done)}")
        for c in done:
            for e in c["ownership"]:
                if e.get("lost_by") == "merged_back":
                    tests = ", ".join(f"{j['absorb']}({j['absorb_size']})->{j['keep']}({j['keep_size']}) "
                                      f"{j['test']}" for j in e["joined"])
                    lines.append(f"- {c['room']} ({c['category']}): own region {e['own_region']} lost at node "
                                 f"{e['n']}{' (finish)' if e['at_finish'] else ''}: {tests}")
    same = [r["tour"] for r in rows if not r["same_map_as_plain_run"]]
    lines.append("Observed runs equal to plain runs: " + ("all" if not same else "NOT " + ", ".join(same)))
    return lines


def _f(x: float | None) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.3f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tours", default=None, help="comma-separated seeds (default: every seed of CASES)")
    ap.add_argument("--rooms", default=None, help="comma-separated SEED:ROOM cases instead of CASES (e.g. 0:R15)")
    ap.add_argument("--tours-dir", type=Path, default=Path("/tmp/semmap_lang_tours"),
                    help="simulated tours, DIR/tourS (simulated when absent; language_diagnostics' default)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "segmentation_diagnostics.json"))
    ap.add_argument("--from-json", action="store_true", help="only print the summary of OUT (no mapping)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="config overrides of both runs (e.g. issue 18's options, particles.seed)")
    args = ap.parse_args()
    if args.from_json:
        print("\n".join(summarise(read_results(Path(args.out)))))
        return
    config = SemmapConfig().with_overrides(config_overrides(args.set)) if args.set else None
    cases = CASES if args.rooms is None else [(int(s), r) for s, r in (x.split(":") for x in args.rooms.split(","))]
    if args.tours:
        keep = {int(s) for s in args.tours.split(",")}
        cases = [c for c in cases if c[0] in keep]
    by_seed: dict[int, list[str]] = {}
    for s, r in cases:
        by_seed.setdefault(s, []).append(r)
    rows = []
    for s, rooms in by_seed.items():
        rows.append(diagnose(s, rooms, args.tours_dir, config))
        print(f"tour{s}: " + ", ".join(f"{c['room']} {c['cause']}" for c in rows[-1]["rooms"])
              + ("" if rows[-1]["same_map_as_plain_run"] else "  (OBSERVED MAP DIFFERS)"), flush=True)
    write_results(Path(args.out), _finite(rows), indent=1)
    print("\n".join(summarise(rows)))


if __name__ == "__main__":
    main()
