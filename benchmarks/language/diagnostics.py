"""Why does language help a region or not? Per-case diagnosis on the simulated tours (issue 5).

For every tour (``semmap simulate --seed S``) the tour is mapped with and without language; then, on the
ML particle:

* per true room: semantic accuracy with / without, its nodes' map regions (purity), and each egocentric
  utterance about it: was the robot's last node inside the named room when it was said, and how much of
  the room's nodes share that node's final map region;
* per allocentric map-frame utterance (every one, and flagged when its landmarks were never labelled,
  the Fig. 8 case): at grounding time (latest re-grounding), which map regions received a label factor
  with what P(Φ = 1), the true region holding most of each one's nodes, and the P(Φ = 1) the true
  referent's regions got; at the end, the rank of the named label in the referent's main map region.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python -m benchmarks.language.diagnostics [--seeds 6] [--first 100]
[--tours DIR] [--set FIELD=JSON] [--config-set SECTION.FIELD=VALUE ...]``
→ ``benchmarks/results/language_diagnostics.json`` plus a short summary on stdout.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

import mapping.language.grounding as grounding
from benchmarks.cli import config_overrides
from benchmarks.language.common import observed_map, simulated_tour
from benchmarks.provenance import write_results
from mapping.config import LanguageConfig, SemmapConfig
from mapping.evaluation.map_metrics import evaluate_map
from mapping.io.truth import read_truth
from mapping.language.labels import resolve_label
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import ClauseGrounded, ClauseGroundingStarted, MapperEvent

ROOT = Path(__file__).resolve().parents[2]

OUT = ROOT / "benchmarks" / "results" / "language_diagnostics.json"


def _majority(regions: list[str]) -> tuple[str, float]:
    c = Counter(regions)
    r, k = c.most_common(1)[0]
    return r, k / len(regions)


class Recorder:
    """A mapper observer keeping, per (particle, key, clause), where the factors of a spatial clause went (the
    latest grounding), and for allocentric ones why (:func:`explain`, before the clause's factors are attached).
    Needs every particle grounded on its own (``LanguageConfig.dedupe_grounding = False``: the same map)."""

    def __init__(self, truth, lines: list[dict]) -> None:  # type: ignore[no-untyped-def]
        self.mapper: SemanticGraphMapper | None = None
        self.truth = truth
        self.lines = lines
        self.calls: dict[tuple[int, str], dict[int, dict]] = {}
        self._started: dict[tuple[int, str, int], tuple[list[str], dict | None]] = {}

    def __call__(self, ev: MapperEvent) -> None:
        if not isinstance(ev, (ClauseGroundingStarted, ClauseGrounded)) or ev.clause.relation is None:
            return
        assert self.mapper is not None
        p = self.mapper.particles[ev.particle]
        at = (ev.particle, ev.key, ev.clause_index)
        if isinstance(ev, ClauseGroundingStarted):
            nodes = self.mapper.nodes
            node_true = [self.truth.at(nodes[i].t).region for i in range(len(p.topology.region_of))]
            why = None
            line = self.lines[int(ev.key.split(":")[1])] if ev.key.startswith("utterance:") else None
            if line is not None and line["kind"] == "allocentric":
                why = explain(p, ev.clause, node=ev.node, cfg=self.mapper.config.language, node_true=node_true,
                              line=line, truth=self.truth, nodes=nodes)  # before the clause's own factors are attached
            self._started[at] = (node_true, why)
            return
        node_true, why = self._started.pop(at)
        got = []
        for r, rho in sorted(ev.regions, key=lambda kv: -kv[1]):
            maj, purity = _majority([node_true[i] for i in p.topology.members[r]])
            got.append({"region": r, "rho": round(rho, 3), "true": maj, "purity": round(purity, 2),
                        "nodes": len(p.topology.members[r])})
        # Keyed by the clause: a re-grounding overwrites, the first clause stays first.
        self.calls.setdefault((ev.particle, ev.key), {})[ev.clause_index] = {
            "node": ev.node, "robot_in": node_true[ev.node], "skipped": ev.skipped, "factors": got,
            "node_true": node_true, "why": why,
        }


def _true_category(truth, nodes, node_true: list[str], region_id: str) -> str:  # type: ignore[no-untyped-def]
    for i, t in enumerate(node_true):
        if t == region_id:
            return truth.at(nodes[i].t).category
    return "?"


def explain(p, clause, *, node: int, cfg, node_true: list[str], line: dict, truth, nodes) -> dict:  # type: ignore[no-untyped-def]
    """Where one allocentric clause's P(Φ = 1) goes and why (ML particle, before its factors are attached):
    per candidate its true region, Φ (relation model, landmarks marginalised), ℓ (how well its label belief
    explains the word: the exclusive-referent competitor term) and ρ = P(Φ = 1); the landmark candidates with
    their weights and true regions; Φ recomputed with the true landmark region(s) alone (is the geometry right
    given the right landmark?); and a one-word cause."""
    ctx = grounding._Context(p, node, cfg)
    terms = grounding.allocentric_terms(p, clause, ctx=ctx, cfg=cfg)
    if terms.skipped is not None:
        return {"skipped": terms.skipped}
    majority = {r: _majority([node_true[i] for i in p.topology.members[r]]) for r in terms.regions}
    ref = line["referent"]
    cand = []
    for i, r in enumerate(terms.regions):
        maj, purity = majority[r]
        cand.append({"region": r, "true": maj, "purity": round(purity, 2), "nodes": len(p.topology.members[r]),
                     "true_category": _true_category(truth, nodes, node_true, maj),
                     "phi": round(float(terms.phi[i]), 4), "heard": round(float(terms.heard[0][i]), 4),
                     "rho": round(float(terms.rho[0][i]), 4)})
    by_rho = sorted(cand, key=lambda c: -c["rho"])
    by_phi = sorted(cand, key=lambda c: -c["phi"])
    ref_idx = [i for i, c in enumerate(cand) if c["true"] == ref]

    def rank(order: list[dict]) -> int | None:
        ranks = [k for k, c in enumerate(order) if c["true"] == ref]
        return ranks[0] if ranks else None

    lms = []
    for phrase_set in terms.landmarks:
        lms.append([{"region": r, "true": majority[r][0] if r in majority else "robot", "weight": round(w, 4)}
                    for r, w in phrase_set])
    true_lms = line["landmarks"]
    # the landmark(s) as the truth has them: the map region holding most of each true landmark's nodes
    lm_regions = []
    for lm in true_lms:
        regs = [p.topology.region_of[i] for i, t in enumerate(node_true) if t == lm]
        lm_regions.append(max(set(regs), key=regs.count) if regs else None)
    oracle = None
    if ref_idx and lm_regions and all(r is not None and r in ctx.regions for r in lm_regions):
        sets = [[(r, 1.0)] for r in lm_regions]
        halls = grounding._halls(ctx) if clause.relation in ("across_from", "between") else []
        phi_o = grounding._referent_scores(ctx, clause.relation, sets, halls)
        phi_o = np.where(ctx.ids == ctx.current, 0.0, phi_o)
        order = np.argsort(-phi_o, kind="stable")
        oracle = {"referent_rank": int(next(k for k, i in enumerate(order) if cand[int(i)]["true"] == ref)),
                  "referent_phi": round(float(max(phi_o[i] for i in ref_idx)), 4),
                  "best": [{"true": cand[int(i)]["true"], "true_category": cand[int(i)]["true_category"],
                            "phi": round(float(phi_o[i]), 4)} for i in order[:3]]}
    lm_found = [any(c["region"] == r for c in (lms[k] if k < len(lms) else [])) for k, r in enumerate(lm_regions)]
    if not ref_idx:
        # its nodes, when there are any yet, are a minority of some other region (a mixed region)
        cause = "referent_no_region_of_its_own" if ref in node_true else "referent_not_mapped_when_said"
    elif any(r is None for r in lm_regions):
        cause = "landmark_not_mapped"
    elif rank(by_rho) == 0:
        cause = "top_rho"  # the clause did its part: a miss is then the end belief (appearance, other factors)
    elif oracle is not None and oracle["referent_rank"] > 0:
        cause = "geometry"  # even with the true landmark the relation model prefers another region
    elif not all(lm_found):
        cause = "landmark_pruned"
    elif rank(by_phi) != 0:
        cause = "landmark_weights"  # right landmark candidate, right geometry, other landmarks outweigh it
    else:
        cause = "competitor_term"  # Φ puts it first, the exclusive-referent term gives the mass elsewhere
    return {"cause": cause, "robot_in": node_true[node], "referent_rank_phi": rank(by_phi),
            "referent_rank_rho": rank(by_rho), "candidates": len(cand),
            "referent_phi": round(max((cand[i]["phi"] for i in ref_idx), default=0.0), 4),
            "referent_rho": round(max((cand[i]["rho"] for i in ref_idx), default=0.0), 4),
            "top_rho": by_rho[:4], "top_phi": by_phi[:3], "landmarks": lms, "true_landmark_regions": lm_regions,
            "true_landmark_found": lm_found, "oracle_landmark": oracle,
            "robot_heading": round(float(p.est[node, 2]), 3)}


def diagnose(tour: Path, language: dict | None = None, config: SemmapConfig | None = None) -> dict:
    """The tour mapped without and with language under ``config`` (default: the defaults) with ``language``'s
    LanguageConfig overrides, diagnosed as the module says."""
    truth = read_truth(tour / "truth.jsonl")
    lines = [json.loads(x) for x in (tour / "narration_truth.jsonl").read_text().splitlines() if x.strip()]
    labelled = {ln["referent"] for ln in lines if ln["kind"] == "egocentric"}
    res: dict = {"tour": tour.name}
    maps = {}
    for name, enabled in (("without", False), ("with", True)):
        # every particle grounded on its own, so the recorder sees each
        base = config or SemmapConfig()
        language_cfg = LanguageConfig.model_validate(
            {**base.language.model_dump(), "enabled": enabled, "dedupe_grounding": False, **(language or {})})
        cfg = base.model_copy(update={"language": language_cfg})
        rec = Recorder(truth, lines)
        mapper, digest = observed_map(tour, cfg, rec)
        m = evaluate_map(semantic_map(mapper, input_digest=digest), truth)
        maps[name] = (mapper, m, rec)
    mapper, m_with, rec = maps["with"]
    m_without = maps["without"][1]
    p = mapper.ml_particle()
    node_true = [truth.at(n.t).region for n in mapper.nodes]
    acc_without = {r.region: r.semantic_accuracy for r in m_without.by_region}
    rooms = []
    utter_nodes = {u_i: node for u_i, (_, node) in enumerate(mapper.utterances)}
    for r in m_with.by_region:
        nodes = [i for i, t in enumerate(node_true) if t == r.region]
        regs = Counter(p.topology.region_of[i] for i in nodes)
        cover = []
        for mr, k in regs.most_common():
            members = p.topology.members[mr]
            cover.append({"region": mr, "share_of_room": round(k / len(nodes), 2),
                          "purity": round(sum(node_true[i] == r.region for i in members) / len(members), 2),
                          "top_category": p.semantics.categories[int(np.argmax(p.semantics.category_distribution(mr)))]})
        ego = []
        for u_i, ln in enumerate(lines):
            if ln["kind"] == "egocentric" and ln["referent"] == r.region:
                node = utter_nodes.get(u_i, -1)
                mr = p.topology.region_of[node] if node >= 0 else None
                ego.append({"text": ln["text"], "robot_in_named": node >= 0 and node_true[node] == r.region,
                            "robot_true_region": node_true[node] if node >= 0 else None,
                            "map_region": mr, "room_share_in_that_region":
                                round(sum(1 for i in nodes if p.topology.region_of[i] == mr) / len(nodes), 2)})
        heard = []  # label factors on the room's main map region: (utterance, word, P(Φ = 1))
        if cover:
            sem = p.semantics
            co = np.asarray(sem.model.cooccurrence)
            n_lab = len(sem.labels)
            for n in p.topology.members[cover[0]["region"]]:
                for key, msg in sem.labels_at(n):
                    w = int(np.argmax(msg))
                    rho = (float(np.exp(msg[w])) - 1.0 / n_lab) / (co[w, w] - 1.0 / n_lab)
                    u = lines[int(key.split(":")[1])] if key.startswith("utterance:") else {}
                    heard.append({"key": key, "word": sem.labels[w], "rho": round(rho, 3),
                                  "kind": u.get("kind"), "about_this_room": u.get("referent") == r.region})
        rooms.append({"region": r.region, "category": r.category, "nodes": r.nodes, "heard": heard,
                      "with": round(r.semantic_accuracy, 3), "without": round(acc_without.get(r.region, float("nan")), 3),
                      "cover": cover[:4], "egocentric": ego})
    res["rooms"] = rooms
    allo = []
    for u_i, ln in enumerate(lines):
        if ln["kind"] != "allocentric":
            continue
        key = f"utterance:{u_i}"
        per_clause = rec.calls.get((p.id, key))
        call = next(iter(per_clause.values())) if per_clause else None
        case = {"text": ln["text"], "relation": ln["relation"], "frame": ln["frame"], "referent": ln["referent"],
                "fig8": ln["frame"] == "map" and not any(lm in labelled for lm in ln["landmarks"]),
                "referent_mapped": ln["referent"] in node_true}
        if call is not None:
            case["robot_in"] = call["robot_in"]
            case["skipped"] = call["skipped"]
            case["factors"] = call["factors"]
            case["referent_rho"] = round(sum(f["rho"] for f in call["factors"] if f["true"] == ln["referent"]), 3)
            case["referent_mapped_at_utterance"] = ln["referent"] in call["node_true"]
        if case["referent_mapped"]:
            nodes = [i for i, t in enumerate(node_true) if t == ln["referent"]]
            regs = [p.topology.region_of[i] for i in nodes]
            mr = max(set(regs), key=regs.count)
            lab = resolve_label(p.semantics, ln["referent_label"])
            dist = p.semantics.label_distribution(mr)
            order = list(np.argsort(-dist))
            case["named_rank"] = int(order.index(lab.index)) if lab else None
            case["top_label"] = p.semantics.labels[int(order[0])]
            case["named_p"] = round(float(dist[lab.index]), 3) if lab else None
            case["referent_region"] = int(mr)
            case["referent_region_purity"] = round(sum(node_true[i] == ln["referent"] for i in p.topology.members[mr])
                                                   / len(p.topology.members[mr]), 2)
            case["referent_top_category"] = p.semantics.categories[int(np.argmax(p.semantics.category_distribution(mr)))]
            case["referent_category"] = truth.at(mapper.nodes[nodes[0]].t).category
            if call is not None:
                case["why"] = call["why"]
                if call["why"] and "cause" in call["why"] and case["named_rank"] != 0 and call["why"]["cause"] == "top_rho":
                    case["why"]["cause"] = "end_belief"  # top ρ at grounding, yet not first at the end
            heard = []
            for n in p.topology.members[mr]:
                for k2, msg in p.semantics.labels_at(n):
                    w = int(np.argmax(msg))
                    heard.append({"key": k2, "word": p.semantics.labels[w]})
            case["factors_on_referent"] = heard
        allo.append(case)
    res["allocentric"] = allo
    res["hallway_nodes"] = hallway_loss(maps["without"][0], mapper, node_true, truth, lines)
    res["by_category"] = {c.category: {"with": round(c.semantic_accuracy, 3)} for c in m_with.by_category}
    for c in m_without.by_category:
        res["by_category"].setdefault(c.category, {})["without"] = round(c.semantic_accuracy, 3)
    return res


def _cos(dist: np.ndarray, k: int) -> float:
    return float(dist[k] / max(np.linalg.norm(dist), 1e-12))


def hallway_loss(without, with_, node_true: list[str], truth, lines: list[dict]) -> dict:  # type: ignore[no-untyped-def]
    """Where language costs hallway nodes accuracy (ML particles): Σ over true-hallway nodes of
    cos(without) − cos(with), split by the node's map region in the with-language map: pure (≥ 80 % hallway
    nodes) or mixed, and whether an egocentric label sits in it (a room named while standing in a mixed region)."""
    pw, p = without.ml_particle(), with_.ml_particle()
    hall_cat = p.semantics.categories.index("hallway")
    is_hall = [truth.at(n.t).category == "hallway" for n in with_.nodes]
    out: dict[str, list[float]] = defaultdict(lambda: [0, 0.0])
    for i, h in enumerate(is_hall):
        if not h:
            continue
        r, rw = p.topology.region_of[i], pw.topology.region_of[i]
        members = p.topology.members[r]
        pure = sum(is_hall[j] for j in members) / len(members) >= 0.8
        ego = any(key.startswith("utterance:") and lines[int(key.split(":")[1])]["kind"] == "egocentric"
                  for j in members for key, _ in p.semantics.labels_at(j))
        k = ("pure" if pure else "mixed") + (" +egocentric" if ego else "")
        d = _cos(pw.semantics.category_distribution(rw), hall_cat) - _cos(p.semantics.category_distribution(r), hall_cat)
        out[k][0] += 1
        out[k][1] += d
    return {k: {"nodes": v[0], "loss_sum": round(v[1], 2)} for k, v in out.items()}


def summary(all_res: list[dict]) -> dict:
    cat = defaultdict(lambda: {"with": [], "without": []})
    ego_in, ego_total, ego_share = 0, 0, []
    worse = []
    for res in all_res:
        for c, v in res["by_category"].items():
            for k in ("with", "without"):
                if k in v:
                    cat[c][k].append(v[k])
        for r in res["rooms"]:
            for e in r["egocentric"]:
                ego_total += 1
                ego_in += e["robot_in_named"]
                ego_share.append(e["room_share_in_that_region"])
            if r["with"] < r["without"] - 0.05:
                worse.append((res["tour"], r["region"], r["category"], r["without"], r["with"]))
    hall: dict[str, list[float]] = defaultdict(lambda: [0, 0.0])
    for res in all_res:
        for k, v in res.get("hallway_nodes", {}).items():
            hall[k][0] += v["nodes"]
            hall[k][1] += v["loss_sum"]
    f8 = [c for res in all_res for c in res["allocentric"] if c["fig8"] and c["referent_mapped"]]
    return {
        "by_category": {c: {k: round(float(np.mean(v)), 3) for k, v in d.items()} for c, d in sorted(cat.items())},
        "egocentric": {"utterances": ego_total, "robot_in_named_room": ego_in,
                       "mean_room_share_in_grounded_region": round(float(np.mean(ego_share)), 2) if ego_share else None},
        "rooms_worse_with_language": worse,
        "hallway_nodes_loss": {k: {"nodes": v[0], "loss_sum": round(v[1], 2)} for k, v in sorted(hall.items())},
        "fig8_mapped": len(f8), "fig8_named_first": sum(c.get("named_rank") == 0 for c in f8),
        "fig8_referent_mapped_at_utterance": sum(bool(c.get("referent_mapped_at_utterance")) for c in f8),
        "fig8_referent_got_factor": sum(c.get("referent_rho", 0) > 0 for c in f8),
        "fig8_misses_by_cause": dict(Counter((c.get("why") or {}).get("cause", "no_record")
                                             for c in f8 if c.get("named_rank") != 0)),
        "fig8_hits_by_cause": dict(Counter((c.get("why") or {}).get("cause", "no_record")
                                           for c in f8 if c.get("named_rank") == 0)),
        "fig8_misses_by_relation": dict(Counter(c["relation"] for c in f8 if c.get("named_rank") != 0)),
        "fig8_by_relation": dict(Counter(c["relation"] for c in f8)),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first", type=int, default=0, help="first seed (e.g. 100: held-out tours, not the benchmark's)")
    ap.add_argument("--tours", type=Path, default=Path("/tmp/semmap_lang_tours"))
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=JSON", help="LanguageConfig override")
    ap.add_argument("--config-set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                    help="the mapping's config overrides (e.g. issue 18's options)")
    args = ap.parse_args()
    overrides = {k: json.loads(v) for k, v in (a.split("=", 1) for a in args.set)}
    config = SemmapConfig().with_overrides(config_overrides(args.config_set)) if args.config_set else None
    out = []
    for seed in range(args.first, args.first + args.seeds):
        tour = simulated_tour(args.tours, seed)
        out.append(diagnose(tour, overrides, config))
        print(f"seed {seed} done", flush=True)
    report = {"language_overrides": overrides, "config_overrides": args.config_set, "summary": summary(out),
              "tours": out}
    write_results(args.out, report, indent=1)
    print(json.dumps(report["summary"], indent=1))


if __name__ == "__main__":
    main()
