"""Narration grounding on simulated tours (issue 5 "Measure"; ICRA 2014 Table II and Fig. 8).

1. Semantic accuracy by category WITH and WITHOUT language (``config.language.enabled``), mean over tours.
2. Fig. 8: allocentric utterances whose landmark region was never labelled egocentrically: is the named
   label first in the label distribution of the map region holding most of the referent's nodes (ML
   particle)? Reported as mapped by ``semmap map`` and after one final re-grounding
   (:meth:`Narration.reground`, for utterances about rooms mapped after the last utterance).
3. Cost per utterance (parse + ground) at 10 particles and 100 regions (synthetic layout).

Run: ``OMP_NUM_THREADS=1 .venv/bin/python -m benchmarks.language.grounding [--seeds 20] [--first 0]
[--tours DIR]``
→ ``benchmarks/results/language_grounding.json``; ``--set FIELD=JSON`` (LanguageConfig, with-language run)
and ``--semantics FIELD=JSON`` (SemanticsConfig, both runs) for ablations, ``--out`` elsewhere.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from benchmarks.language.common import simulated_tour
from benchmarks.language.fig8 import fig8_cases
from benchmarks.provenance import write_results
from mapping.config import LanguageConfig, PoseGraphConfig, SemmapConfig
from mapping.evaluation.map_metrics import evaluate_map
from mapping.io.truth import read_truth
from mapping.language.grounding import Narration
from mapping.map_export import semantic_map
from mapping.filter.particle import Particle
from mapping.pipeline import map_path
from mapping.filter.pose_graph import PoseGraph
from mapping.semantics.builtin import semantic_layer_factory
from mapping.filter.topology import Topology

ROOT = Path(__file__).resolve().parents[2]

OUT = ROOT / "benchmarks" / "results" / "language_grounding.json"


def _by_category(mapper, digest: str, tour: Path) -> dict[str, float]:  # type: ignore[no-untyped-def]
    m = evaluate_map(semantic_map(mapper, input_digest=digest), read_truth(tour / "truth.jsonl"))
    return {c.category: c.semantic_accuracy for c in m.by_category} | {"_all": m.semantic_accuracy}


CASES: list[dict] = []  # one record per Fig. 8 case (relation, landmark category, outcome)


def laser_coverage(tour: Path, *, scan_step: int = 4, beam_step: int = 2, ds: float = 0.2) -> dict[str, float]:
    """True room id → share of its free pixels that a laser beam crossed (every 4th scan, every 2nd beam,
    0.2 m samples along each beam, dilated by 0.1 m), from the true poses. Tells whether a room the robot never
    entered was at least seen from the corridor (through its door): the map still has no region for it, because
    regions are sets of trajectory nodes (§III-A)."""
    from PIL import Image
    from scipy import ndimage

    floor = json.loads((tour / "floor.json").read_text())
    rooms = np.asarray(Image.open(tour / "rooms.png")).astype(np.int32) - 1
    res, (h, w) = float(floor["resolution"]), rooms.shape
    tx, ty, tt = floor["truth_frame_in_map"]
    c, s = np.cos(tt), np.sin(tt)
    truth = read_truth(tour / "truth.jsonl")
    seen = np.zeros(rooms.shape, dtype=bool)
    k = 0
    for line in (tour / "tour.jsonl").open():
        if '"scan"' not in line[:40]:
            continue
        k += 1
        if k % scan_step:
            continue
        ev = json.loads(line)
        rec = truth.at(ev["t"])
        x, y, th = tx + c * rec.x - s * rec.y, ty + s * rec.x + c * rec.y, rec.theta + tt
        r = np.array([ev["range_max"] if v is None else v for v in ev["ranges"]], dtype=float)[::beam_step]
        a = ev["angle_min"] + ev["angle_increment"] * np.arange(len(ev["ranges"]))[::beam_step]
        steps = np.arange(0.0, float(ev["range_max"]), ds)
        m = steps[None, :] < r[:, None] - 0.1
        px = x + steps[None, :] * np.cos(th + a)[:, None]
        py = y + steps[None, :] * np.sin(th + a)[:, None]
        cols, rows = np.floor(px[m] / res).astype(int), np.floor(h - py[m] / res).astype(int)
        ok = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
        seen[rows[ok], cols[ok]] = True
    seen = ndimage.binary_dilation(seen, np.ones((5, 5), bool))
    area = np.bincount(rooms[rooms >= 0], minlength=len(floor["rooms"]))
    hit = np.bincount(rooms[(rooms >= 0) & seen], minlength=len(floor["rooms"]))
    return {room["id"]: float(hit[i] / max(area[i], 1)) for i, room in enumerate(floor["rooms"])}


def _fig8(mapper, tour: Path, *, record: str | None = None) -> tuple[int, int, int, int]:  # type: ignore[no-untyped-def]
    """(cases, named label first, category first, unmapped referents) over never-labelled-landmark utterances
    (:func:`benchmarks.language.fig8.fig8_cases`); ``record``: each case also goes to :data:`CASES`."""
    lines = [json.loads(x) for x in (tour / "narration_truth.jsonl").read_text().splitlines() if x.strip()]
    cases = fig8_cases(mapper, lines, read_truth(tour / "truth.jsonl"))
    coverage = laser_coverage(tour) if record else {}
    for c in cases if record else ():
        ln = c["line"]
        CASES.append({"tour": tour.name, "text": ln["text"], "relation": ln["relation"],
                      "landmark_categories": c["landmark_categories"], "mapped": c["mapped"],
                      "named_first": c["named_first"],
                      # the referent also named egocentrically in the tour: then the label need not come from this
                      # utterance
                      "referent_labelled": c["referent_labelled"],
                      # the paper's Fig. 8 case proper: the landmark is a region of the map, only never labelled
                      "landmarks_mapped": c["landmarks_mapped"],
                      "referent_laser_coverage": round(coverage.get(ln["referent"], float("nan")), 3)})
    return (len(cases), sum(c["named_first"] for c in cases), sum(c["category_first"] for c in cases),
            sum(not c["mapped"] for c in cases))


def tours(seeds: list[int], *, language: dict | None = None, tour_dir: Path | None = None,
          semantics: dict | None = None, without: dict | None = None) -> dict:
    acc: dict[str, dict[str, list[float]]] = {"with": defaultdict(list), "without": defaultdict(list),
                                              "with_final_reground": defaultdict(list)}
    per_tour: dict[str, dict[str, dict[str, float]]] = {k: defaultdict(dict) for k in acc}  # seed → value
    fig8 = {"as_mapped": [0, 0, 0, 0], "final_reground": [0, 0, 0, 0]}
    utter = 0
    with tempfile.TemporaryDirectory() as tmp:
        for seed in seeds:
            tour = simulated_tour(tour_dir or Path(tmp), seed)
            utter += sum(1 for _ in (tour / "narration_truth.jsonl").open())
            for name, enabled in ((("without", False),) if without is None else ()) + (("with", True),):
                base = SemmapConfig()
                cfg = base.model_copy(update={"language": LanguageConfig(enabled=enabled, **(language or {})),
                                              "semantics": base.semantics.model_copy(update=semantics or {})})
                mapper, digest = map_path(tour, config=cfg)
                for c, v in _by_category(mapper, digest, tour).items():
                    acc[name][c].append(v)
                    per_tour[name][c][str(seed)] = v
                if enabled:
                    fig8["as_mapped"] = [a + b for a, b in zip(fig8["as_mapped"], _fig8(mapper, tour, record="as_mapped"))]
                    assert mapper.narration is not None  # language on
                    mapper.narration.reground(mapper.particles)
                    for c, v in _by_category(mapper, digest, tour).items():
                        acc["with_final_reground"][c].append(v)
                    fig8["final_reground"] = [a + b for a, b in zip(fig8["final_reground"], _fig8(mapper, tour))]
            w = acc["without"]["_all"][-1] if acc["without"]["_all"] else float("nan")
            print(f"seed {seed}: without {w:.3f} with {acc['with']['_all'][-1]:.3f}", flush=True)
    table = {name: {c: {"mean": float(np.mean(v)), "tours": len(v), "per_tour": per_tour[name][c]} for c, v in d.items()}
             for name, d in acc.items()}
    if without is not None:  # reused from an earlier run of the same commit and semantics (quick ablations)
        table["without"] = without
    f8 = {k: {"cases": v[0], "named_label_first": v[1], "category_first": v[2], "referent_unmapped": v[3],
              "fraction_named_first_of_mapped": v[1] / max(v[0] - v[3], 1)} for k, v in fig8.items()}
    by_lm: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for c in CASES:
        if c["mapped"]:
            k = "hallway landmark" if "hallway" in c["landmark_categories"] else "room landmark"
            by_lm[k][0] += 1
            by_lm[k][1] += c["named_first"]
    f8["as_mapped"]["by_landmark"] = {k: {"mapped": v[0], "named_first": v[1]} for k, v in by_lm.items()}
    both = [c for c in CASES if c["mapped"] and c["landmarks_mapped"]]
    f8["as_mapped"]["referent_and_landmarks_mapped"] = {"cases": len(both), "named_first": sum(c["named_first"] for c in both),
                                                        "referent_never_labelled": sum(not c["referent_labelled"] for c in both),
                                                        "named_first_referent_never_labelled":
                                                            sum(c["named_first"] and not c["referent_labelled"] for c in both)}
    f8["as_mapped"]["fraction_named_first_of_all"] = f8["as_mapped"]["named_label_first"] / max(f8["as_mapped"]["cases"], 1)
    cov = [c["referent_laser_coverage"] for c in CASES if not c["mapped"]]
    f8["as_mapped"]["unmapped_referents_laser_coverage"] = {
        "cases": len(cov), "median": float(np.median(cov)) if cov else None,
        "at_least_half_seen": int(sum(v >= 0.5 for v in cov))}
    only = [c for c in CASES if c["mapped"] and not c["referent_labelled"]]
    f8["as_mapped"]["referent_never_labelled"] = {"mapped": len(only), "named_first": sum(c["named_first"] for c in only)}
    cats = [c for c in table["with"] if c != "_all"]
    table["mean_gain_over_categories"] = float(np.mean([table["with"][c]["mean"] - table["without"][c]["mean"] for c in cats]))
    out = {"seeds": seeds, "utterances": utter, "semantic_accuracy": table, "fig8_unlabelled_landmark": f8,
           "fig8_cases": CASES}
    out["ci95"] = bootstrap(out)
    return out


def pool(results: list[dict]) -> dict:
    """Several results files of disjoint seeds as one: per-tour values and Fig. 8 cases joined, means recomputed."""
    seeds = [s for r in results for s in r["seeds"]]
    configs = {json.dumps([r["language_overrides"], r.get("semantics_overrides", {})], sort_keys=True) for r in results}
    if len(set(seeds)) < len(seeds) or len(configs) > 1:
        raise SystemExit("--pool: the files must hold disjoint seeds of one configuration")
    table: dict = {}
    for name in ("with", "without"):
        cats = sorted({c for r in results for c in r["semantic_accuracy"][name]})
        table[name] = {}
        for c in cats:
            per = {t: v for r in results for t, v in r["semantic_accuracy"][name].get(c, {}).get("per_tour", {}).items()}
            table[name][c] = {"mean": float(np.mean(list(per.values()))), "tours": len(per), "per_tour": per}
    cats = [c for c in table["with"] if c != "_all"]
    table["mean_gain_over_categories"] = float(np.mean([table["with"][c]["mean"] - table["without"][c]["mean"] for c in cats]))
    cases = [c for r in results for c in r["fig8_cases"]]
    out = {"language_overrides": results[0]["language_overrides"],
           "semantics_overrides": results[0].get("semantics_overrides", {}),
           "mapped_at": [r.get("commit") for r in results], "seeds": seeds, "semantic_accuracy": table,
           "fig8_cases": cases, "fig8_mapped": sum(c["mapped"] for c in cases),
           "fig8_named_first_of_mapped": sum(c["mapped"] and c["named_first"] for c in cases)}
    out["ci95"] = bootstrap(out)
    return out


def _gain(acc: dict, pick: list[str]) -> float:
    """Mean over categories of (with − without) on the tours ``pick`` (repeats count), from per-tour values."""
    g = []
    for c in (c for c in acc["with"] if c != "_all"):
        w, wo = acc["with"][c]["per_tour"], acc["without"][c]["per_tour"]
        both = [t for t in pick if t in w and t in wo]
        if both:
            g.append(np.mean([w[t] for t in both]) - np.mean([wo[t] for t in both]))
    return float(np.mean(g))


def _interval(draws: list[float]) -> list[float]:
    """The central 95 % of bootstrap draws (NaN draws, a resample without cases, left out)."""
    return [float(np.nanpercentile(draws, 2.5)), float(np.nanpercentile(draws, 97.5))]


def compare(base: dict, other: dict, *, draws: int = 2000, seed: int = 0) -> dict:
    """``other`` − ``base`` on the same tours (two results files of one seed set): the change of the mean gain and
    of the Fig. 8 count, with 95 % intervals from a bootstrap that draws tours for both at once (so the spread of
    tours, which both share, cancels)."""
    if base["seeds"] != other["seeds"]:
        raise SystemExit("--compare: the two files hold other seeds")
    tours = [str(s) for s in base["seeds"]]

    def gain(res: dict, pick: list[str]) -> float:
        return _gain(res["semantic_accuracy"], pick)

    def hits(res: dict) -> dict[str, int]:
        out: dict[str, int] = defaultdict(int)
        for c in res["fig8_cases"]:
            out[str(c["tour"]).removeprefix("tour")] += int(c["mapped"] and c["named_first"])
        return out

    hb, ho = hits(base), hits(other)
    rng = np.random.default_rng(seed)
    dg, dh = [], []
    for _ in range(draws):
        pick = list(rng.choice(tours, size=len(tours)))
        dg.append(gain(other, pick) - gain(base, pick))
        dh.append(sum(ho[t] - hb[t] for t in pick))
    return {"mean_gain_change": gain(other, tours) - gain(base, tours), "mean_gain_change_ci95": _interval(dg),
            "fig8_named_first_change": sum(ho[t] - hb[t] for t in tours), "fig8_named_first_change_ci95": _interval(dh),
            "tours": len(tours), "draws": draws}


def bootstrap(result: dict, *, draws: int = 2000, seed: int = 0) -> dict | None:
    """95 % intervals of the mean gain over categories and of the Fig. 8 fraction (named label first among mapped
    referents), from a paired bootstrap over tours: the with and without columns and the cases of one tour are drawn
    together, so the interval is the spread a different set of as many tours would give. None when a column has no
    per-tour values (an old ``--without-from`` file)."""
    acc = result["semantic_accuracy"]
    cats = [c for c in acc["with"] if c != "_all"]
    if any("per_tour" not in acc[k][c] for k in ("with", "without") for c in cats):
        return None
    tours = [str(s) for s in result["seeds"]]
    rng = np.random.default_rng(seed)
    cases = [(str(c["tour"]).removeprefix("tour"), c["named_first"]) for c in result["fig8_cases"] if c["mapped"]]
    gains, fig8 = [], []
    for _ in range(draws):
        pick = rng.choice(tours, size=len(tours))
        gains.append(_gain(acc, list(pick)))
        count = {t: int(n) for t, n in zip(*np.unique(pick, return_counts=True))}
        hits = [(count.get(t, 0), ok) for t, ok in cases]
        total = sum(n for n, _ in hits)
        fig8.append(sum(n for n, ok in hits if ok) / total if total else float("nan"))
    return {"mean_gain_over_categories": _interval(gains), "fig8_fraction_named_first_of_mapped": _interval(fig8),
            "draws": draws, "tours": len(tours)}


def synthetic_particles(n_particles: int, n_regions: int, rng: np.random.Generator) -> list[Particle]:
    """Rooms of 6 nodes on both sides of parallel corridors, ``n_regions`` regions in all."""
    out, layer = [], semantic_layer_factory(SemmapConfig().semantics)  # the mapper's default layer
    for pid in range(n_particles):
        topo, poses = Topology(), []
        sem = layer()
        for r in range(n_regions):
            rid = topo.new_region()
            hall = r % 5 == 0
            base = np.array([(r // 10) * 12.0, (r % 10) * 4.0])
            pts = base + (np.column_stack([np.arange(6.0) * 2, np.zeros(6)]) if hall else rng.normal(0, 0.7, (6, 2)))
            for xy in pts:
                k = len(poses)
                topo.add_node(k, rid)
                sem.add_node(k, rid)
                sem.observe_appearance(k, "laser", {"hallway": 0.8, "room": 0.1, "open_area": 0.1} if hall
                                       else {"room": 0.8, "hallway": 0.1, "open_area": 0.1})
                poses.append([*xy, 0.0])
        out.append(Particle(id=pid, topology=topo, poses=PoseGraph(config=PoseGraphConfig()), semantics=sem,
                            est=np.array(poses)))
    return out


def cost() -> dict:
    rng = np.random.default_rng(0)
    particles = synthetic_particles(10, 100, rng)
    texts = ["this is the kitchen", "the lounge is down the hall", "the lab is between the office and the kitchen",
             "the office is across from the lab", "the study is on the left", "we are next to the conference room",
             "the meeting room is just past the lounge", "the elevator lobby is near the office"]
    cfg = LanguageConfig(reground=False)
    narration = Narration(cfg)
    times = []
    for i, text in enumerate(texts * 3):
        node = int(rng.integers(len(particles[0].est)))
        t0 = time.perf_counter()
        narration.hear(particles, text, node=node)
        times.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    narration.reground(particles)
    reground = time.perf_counter() - t0
    live = sum(1 for h in narration.heard.values() if h.parse.kind == "allocentric")
    return {"particles": 10, "regions": 100, "utterances": len(times),
            "ms_per_utterance_all_particles": {"median": 1000 * float(np.median(times)), "max": 1000 * float(np.max(times))},
            "ms_reground_all": 1000 * reground, "allocentric_regrounded": live}


def _commit() -> str:
    """HEAD and whether the working tree differs (the shared checkout changes under a run)."""
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True,
                           text=True).stdout.strip()
    return head + ("+dirty" if dirty else "")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first", type=int, default=0, help="first seed (100: held-out tours for fitting constants)")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=JSON",
                    help="LanguageConfig override for the with-language run (ablations), e.g. exclusive_referent=false")
    ap.add_argument("--semantics", action="append", default=[], metavar="FIELD=JSON",
                    help="SemanticsConfig override for both runs, e.g. model='\"/tmp/model.json\"'")
    ap.add_argument("--tours", type=Path, default=None, help="keep the simulated tours here (reused when present)")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--no-cost", action="store_true")
    ap.add_argument("--cost-only", action="store_true", help="only the cost per utterance (10 particles x 100 regions)")
    ap.add_argument("--without-from", type=Path, default=None,
                    help="reuse the without-language column of this results file (same commit, seeds, --semantics)")
    ap.add_argument("--pool", type=Path, nargs="+", default=None, metavar="FILE",
                    help="pool results files of disjoint seeds (same configuration) into --out, with intervals")
    ap.add_argument("--compare", type=Path, nargs=2, default=None, metavar=("BASE", "OTHER"),
                    help="paired change OTHER - BASE (two results files of the same seeds), with intervals")
    args = ap.parse_args()
    if args.compare:
        base, other = (json.loads(f.read_text()) for f in args.compare)
        # both with-language runs must share the without column (--without-from) for the change to be paired
        diff = compare(base, other) | {"base": str(args.compare[0]), "other": str(args.compare[1])}
        print(json.dumps(diff))
        if args.out != OUT:
            write_results(args.out, diff)
        return
    if args.pool:
        pooled = pool([json.loads(f.read_text()) for f in args.pool])
        pooled["pooled_from"] = [str(f) for f in args.pool]
        write_results(args.out, pooled)
        sa = pooled["semantic_accuracy"]
        print(f"{len(pooled['seeds'])} tours: mean gain {sa['mean_gain_over_categories']:+.3f}, Fig. 8 "
              f"{pooled['fig8_named_first_of_mapped']} of {pooled['fig8_mapped']}; 95 %: {json.dumps(pooled['ci95'])}")
        return
    overrides = {k: json.loads(v) for k, v in (a.split("=", 1) for a in args.set)}
    sem = {k: json.loads(v) for k, v in (a.split("=", 1) for a in args.semantics)}
    report: dict = {"language_overrides": overrides, "semantics_overrides": sem, "commit": _commit()}
    if not args.no_cost:
        report["cost"] = cost()
        print(json.dumps(report["cost"]), flush=True)
    if args.cost_only:
        write_results(args.out, report)
        return
    seeds = list(range(args.first, args.first + args.seeds))
    without = None
    if args.without_from is not None:
        prev = json.loads(args.without_from.read_text())
        if prev["seeds"] != seeds or prev.get("semantics_overrides", {}) != sem:
            raise SystemExit(f"{args.without_from}: other seeds or semantics overrides")
        without = prev["semantic_accuracy"]["without"]
        report["without_from"] = str(args.without_from)
    report |= tours(seeds, language=overrides, tour_dir=args.tours, semantics=sem, without=without)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_results(args.out, report)
    sa = report["semantic_accuracy"]
    print(f"mean gain over categories {sa['mean_gain_over_categories']:+.3f}")
    for c in sorted(sa["with"]):
        print(f"{c:16s} without {sa['without'][c]['mean']:.3f}  with {sa['with'][c]['mean']:.3f}  "
              f"with+final {sa['with_final_reground'][c]['mean']:.3f}")
    print(json.dumps(report["fig8_unlabelled_landmark"]))
    print(f"95 % intervals (paired bootstrap over tours): {json.dumps(report['ci95'])}")


if __name__ == "__main__":
    main()
