"""Language gain under varied narrators (issue 19 items 1 and 4): does narration ever make the map worse?

Every tour (ipa floor plan × seed) is simulated once with the guide speaking at every narration moment
(``narration_per_room = 1``: 1 s in, mid-dwell at every stop, 40 % along every hallway stretch). Each
*narrator* rewrites that tour's utterances before mapping:

* **density**: ``every`` keeps them all; ``1/k`` keeps round(visits / k) of them (at least one), drawn at
  random (seeded by tour and narrator) from every moment, hallway ones included: one utterance per k visits in
  number, but about half of them said in a hallway (``third``, ``quarter``).
* **every room** (``dense_every_room``): ``dense``'s lines, and for every room the robot enters that no line
  names (a room whose stop line was allocentric about another room, or a room passed through without a stop) one
  egocentric line said in it (:func:`every_room_lines`): the top of issue 19's density range, "from every room",
  read as every room entered named. ``dense`` is kept unchanged so earlier figures stay comparable.
* **placement** (``visited``): ``1/k`` per visited room instead: the tour's distinct stop rooms, round(rooms / k)
  of them (at least one) drawn at random, each with the line said at its first stop (egocentric or allocentric
  at the simulator's mix, ``allocentric_fraction``); nothing said in a hallway (``third_visited``). The guide
  speaks in one of every k rooms it visits, the density issue 19's target names.
* **timing** (utterances said at a stop, egocentric or map-frame allocentric): ``middle`` (the simulator's
  mid-dwell), ``enter`` (1 s after the robot entered the room on that visit), ``after`` (2 s after it left:
  a guide, or a speech pipeline, that lags). Words are unchanged, so a late "this is the kitchen" is said in
  the hallway: the case a grounding must not turn into a wrong region. Robot-frame utterances keep their time
  (their truth depends on the pose).
* **phrasing**: ``templates`` (the simulator's) or ``r2r``: wording whose frames occur in the R2R route
  instructions (``../shared/data/r2r_instructions``, read at run time: a frame not found there stops the run),
  e.g. "there is a lab on your left", "you are in the office", "the lounge is down the hall".

Each tour is mapped once without language and once per narrator with it (10 particles, particle seed = tour
seed). The **language gain** of a tour is the mean over the true categories the tour holds of (semantic accuracy
with − without), §V-D's cosine per true region, in points (:func:`tour_gain`). Reported per narrator: every
tour's gain, the mean, the mean per seed, the worst tour and the worst building (mean over its seeds), and the
tours with a negative gain. Nothing is fitted here: the grounding's constants come from other buildings (see
``docs/language.md``), so no score is on a building anything was fitted on.

``--diagnose`` adds, per tour and narrator, where each clause's label mass went in the ML particle (an observer of
:class:`~mapping.trace.ClauseGrounded`: each referent region's majority true room when it was grounded), summed
into mass on the true referent, on other regions by the category of their truth, and kept back.

``--before FIELD=JSON`` (repeatable) maps every narrator's tours a second time with those overrides on top of
``--set`` (the "before" arm of a change, in the same run, against the same without-language runs): each arm's
table, and per tour the gain before → after.

Run: ``OMP_NUM_THREADS=1 python -m benchmarks.language.narrators [--buildings A,B] [--seeds 0,1,2]
[--narrators dense,third] [--set FIELD=JSON] [--before FIELD=JSON] [--workers 2] [--diagnose] [--out PATH]``
→ ``benchmarks/results/language_narrators.json`` (+ ``.md``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import shutil
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmarks.data import data_root
from benchmarks.provenance import write_results
from mapping.config import LanguageConfig, ParticleConfig, SemmapConfig, SimulationConfig
from mapping.evaluation.map_metrics import evaluate_map
from mapping.io.truth import read_truth
from mapping.map_export import semantic_map
from mapping.pipeline import input_files
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantic_map import input_digest
from mapping.io.sources import open_events
from mapping.simulation.generated_floor import generated_floor
from mapping.simulation.narration import EGOCENTRIC, EGOCENTRIC_ROOM_ONLY, NarrationTruth
from mapping.simulation.ipa_floor import ipa_floor
from mapping.simulation.simulator import simulate_tour
from mapping.trace import ClauseGrounded, MapperEvent

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "benchmarks" / "results" / "language_narrators.json"
BUILDINGS = ["Freiburg52_scan", "Freiburg79_scan", "office_e"]
SEEDS = [0, 1, 2]
_TYPE_ORDER = {"odometry": 0, "scan": 1, "appearance": 2, "utterance": 3}


@dataclass(frozen=True)
class Narrator:
    density: int  # 1: every narration moment; k > 1: one utterance per k visited rooms
    timing: str  # middle | enter | after
    phrasing: str  # templates | r2r
    placement: str = "any"  # any: drawn from every moment; visited: one per k visited rooms, said there
    every_room: bool = False  # also name, egocentrically, every entered room no line names (every_room_lines)


NARRATORS: dict[str, Narrator] = {
    "dense": Narrator(1, "middle", "templates"),
    "dense_every_room": Narrator(1, "middle", "templates", every_room=True),
    "dense_enter": Narrator(1, "enter", "templates"),
    "dense_after": Narrator(1, "after", "templates"),
    "dense_r2r": Narrator(1, "middle", "r2r"),
    "third": Narrator(3, "middle", "templates"),
    "quarter": Narrator(4, "middle", "templates"),
    "third_visited": Narrator(3, "middle", "templates", "visited"),
}

#: R2R-worded forms per relation ({r} referent, {l}/{m} landmarks; a hallway landmark is called "the hall", R2R's
#: usual word). The regex after each is the frame as it occurs in R2R (checked at run time, :func:`check_r2r`).
R2R_FORMS: dict[str | None, list[tuple[str, str]]] = {
    None: [("you are in the {r}", r"\byou are in the \w+")],
    "left_of": [("there is a {r} on your left", r"\bthere is an? \w+ on your left"),
                ("the {r} is the room on the left", r"\bthe room on the left")],
    "right_of": [("there is a {r} on your right", r"\bthere is an? \w+ on your right"),
                 ("the {r} is the room on the right", r"\bthe room on the right")],
    "in_front_of": [("the {r} is straight ahead", r"\bthe \w+ (is )?straight ahead")],
    "behind": [("the {r} is behind you", r"\bbehind you\b")],
    "down": [("the {r} is down the hall", r"\bdown the hall\b")],
    "at_end_of": [("the {r} is at the end of the hall", r"\bat the end of the hall\b")],
    "next_to": [("the {r} is next to the {l}", r"\bnext to the \w+")],
    "near": [("the {r} is near the {l}", r"\bnear the \w+")],
    "across_from": [("the {r} is across from the {l}", r"\bacross from the \w+")],
    "past": [("the {r} is just past the {l}", r"\bjust past the \w+")],
    "between": [("the {r} is between the {l} and the {m}", r"\bbetween the \w+ and the \w+")],
}


def check_r2r(data: Path) -> dict[str, int]:
    """Occurrences of every R2R frame in the R2R val instructions; stops when a frame never occurs."""
    folder = data / "r2r_instructions"
    texts = [s.lower() for f in ("R2R_val_seen.json", "R2R_val_unseen.json")
             for x in json.loads((folder / f).read_text()) for s in x["instructions"]]
    counts = {}
    for rel, forms in R2R_FORMS.items():
        for form, pattern in forms:
            n = sum(len(re.findall(pattern, t)) for t in texts)
            if n == 0:
                raise SystemExit(f"R2R_FORMS[{rel!r}]: frame {pattern!r} does not occur in {folder}")
            counts[form] = n
    return counts


# --- the metric ---------------------------------------------------------------------------------------------


def tour_gain(with_acc: dict[str, float], without_acc: dict[str, float]) -> float:
    """Language gain of one tour in points: mean over the categories both runs scored ("_all" excluded) of
    100 × (accuracy with − without)."""
    cats = sorted(c for c in with_acc if c != "_all" and c in without_acc)
    if not cats:
        raise ValueError("tour_gain: no category scored in both runs")
    return float(100.0 * np.mean([with_acc[c] - without_acc[c] for c in cats]))


def summarise(gains: dict[tuple[str, int], float]) -> dict:
    """Per-tour gains ({(building, seed): points}) → mean, mean per seed, worst tour, worst building (mean over its
    seeds), and the tours with a negative gain."""
    if not gains:
        raise ValueError("summarise: no tours")
    by_building: dict[str, list[float]] = defaultdict(list)
    by_seed: dict[int, list[float]] = defaultdict(list)
    for (b, s), g in gains.items():
        by_building[b].append(g)
        by_seed[s].append(g)
    worst = min(gains, key=lambda k: gains[k])
    building_means = {b: float(np.mean(v)) for b, v in sorted(by_building.items())}
    wb = min(building_means, key=lambda b: building_means[b])
    return {"tours": len(gains), "mean": float(np.mean(list(gains.values()))),
            "per_seed": {str(s): float(np.mean(v)) for s, v in sorted(by_seed.items())},
            "per_building": building_means,
            "worst_tour": {"building": worst[0], "seed": worst[1], "gain": gains[worst]},
            "worst_building": {"building": wb, "gain": building_means[wb]},
            "negative": sorted(f"{b}/{s}" for (b, s), g in gains.items() if g < 0)}


# --- tours and narrators ------------------------------------------------------------------------------------


def base_tour(folder: Path, building: str, seed: int):  # type: ignore[no-untyped-def]
    """The tour with an utterance at every narration moment (written to ``folder`` unless there); ``building`` is an
    ipa floor plan or ``gen:N`` (the generated floor of seed N)."""
    floor = generated_floor(seed=int(building.split(":")[1])) if building.startswith("gen:") else ipa_floor(building)
    tour = simulate_tour(floor, config=SimulationConfig(narration_per_room=1.0),
                         rng=np.random.default_rng(seed))
    if not (folder / "tour.jsonl").exists():
        tour.write(folder)
    return tour


def _visit_bounds(tour, t: float) -> tuple[float, float] | None:  # type: ignore[no-untyped-def]
    """(entered, left) of the true region the robot is in at ``t``, on that visit (0.25 s grid)."""
    grid = np.arange(0.0, tour.trajectory.duration, 0.25)
    region = tour.floor.region_at(tour.trajectory.at(grid)[:, :2])
    i = int(np.clip(np.searchsorted(grid, t), 0, len(grid) - 1))
    r = region[i]
    if r < 0:
        return None
    a = i
    while a > 0 and region[a - 1] == r:
        a -= 1
    b = i
    while b < len(grid) - 1 and region[b + 1] == r:
        b += 1
    return float(grid[a]), float(grid[b])


def _r2r_text(n, rng: np.random.Generator, hall_words: set[str]) -> str:  # type: ignore[no-untyped-def]
    forms = R2R_FORMS.get(n.relation)
    if forms is None:
        return n.text
    form = forms[int(rng.integers(len(forms)))][0]
    lm = ["hall" if w in hall_words else w for w in n.landmark_labels]
    return form.format(r=n.referent_label, l=lm[0] if lm else "", m=lm[1] if len(lm) > 1 else "")


def visited_room_lines(tour, density: int, rng: np.random.Generator) -> list:  # type: ignore[no-untyped-def,type-arg]
    """One line per ``density`` visited rooms: of the tour's distinct stop rooms (first-visit order), round(rooms /
    density) drawn at random (at least one), each with the line said mid-dwell at its first stop; time order."""
    first: dict[int, float] = {}
    for s in tour.trajectory.stops:
        first.setdefault(s.room, round(0.5 * (s.t0 + s.t1), 6))
    said = {round(n.t, 6): n for n in tour.narration}
    rooms = [r for r, t in first.items() if t in said]
    if not rooms:
        return []
    keep = max(1, round(len(first) / density))
    idx = rng.choice(len(rooms), size=min(keep, len(rooms)), replace=False).tolist()
    return sorted((said[first[rooms[i]]] for i in idx), key=lambda n: n.t)


#: A room counts as entered when the robot's true pose stays in it this long (s) on one visit (a doorway graze
#: is not a visit).
ENTERED_S = 1.0


def every_room_lines(tour, lines: list, rng: np.random.Generator) -> list:  # type: ignore[no-untyped-def,type-arg]
    """One egocentric line for every room (hallways aside: guides rarely name them, §V-D) that the robot is in for
    at least :data:`ENTERED_S` on one visit and that no line of ``lines`` has as its referent; said mid-dwell − 1 s
    at its first stop (beside that stop's own line), or, for a room passed through without a stop, in the middle of
    its longest visit; the simulator's egocentric forms and the tour's word for the room."""
    floor, traj = tour.floor, tour.trajectory
    named = {n.referent for n in lines}
    taken = {round(n.t, 6) for n in lines}
    grid = np.arange(0.0, traj.duration, 0.25)
    region = floor.region_at(traj.at(grid)[:, :2])
    longest: dict[int, tuple[float, float]] = {}  # room → (entered, left) of its longest visit
    start = 0
    for i in range(1, len(grid) + 1):
        if i == len(grid) or region[i] != region[start]:
            r = int(region[start])
            span = (float(grid[start]), float(grid[i - 1]))
            if r >= 0 and (r not in longest or span[1] - span[0] > longest[r][1] - longest[r][0]):
                longest[r] = span
            start = i
    first_stop: dict[int, float] = {}
    for s in traj.stops:
        first_stop.setdefault(s.room, max(s.t0, 0.5 * (s.t0 + s.t1) - 1.0))
    out = []
    for r in sorted(longest, key=lambda k: longest[k][0]):
        room = floor.rooms[r]
        if room.category == "hallway" or room.id in named or longest[r][1] - longest[r][0] < ENTERED_S:
            continue
        t = round(first_stop.get(r, 0.5 * sum(longest[r])), 6)
        while t in taken:
            t = round(t - 0.25, 6)
        taken.add(t)
        forms = EGOCENTRIC + EGOCENTRIC_ROOM_ONLY
        label = tour.labels[r]
        out.append(NarrationTruth(t=t, text=forms[int(rng.integers(len(forms)))].format(r=label), kind="egocentric",
                                  relation=None, referent=room.id, landmarks=[], frame="map", referent_label=label,
                                  landmark_labels=[]))
    return out


def narrate_variant(tour, narrator: Narrator, rng: np.random.Generator) -> list[tuple[float, str, dict]]:  # type: ignore[no-untyped-def]
    """The (time, text, narration-truth record) of ``narrator``'s utterances on ``tour``."""
    lines = list(tour.narration)
    if narrator.placement == "visited":
        lines = visited_room_lines(tour, narrator.density, rng)
    elif narrator.density > 1:
        keep = max(1, round(len(tour.trajectory.stops) / narrator.density))
        idx = sorted(rng.choice(len(lines), size=min(keep, len(lines)), replace=False).tolist())
        lines = [lines[i] for i in idx]
    if narrator.every_room:
        lines = sorted(lines + every_room_lines(tour, lines, rng), key=lambda n: n.t)
    stop_times = {round(0.5 * (s.t0 + s.t1), 6) for s in tour.trajectory.stops}
    hall_words = {lab for lab, room in zip(tour.labels, tour.floor.rooms) if room.category == "hallway"}
    out = []
    for n in lines:
        t = n.t
        if narrator.timing != "middle" and n.frame == "map" and round(t, 6) in stop_times:
            bounds = _visit_bounds(tour, t)
            if bounds is not None:
                t = bounds[0] + 1.0 if narrator.timing == "enter" else min(bounds[1] + 2.0, tour.trajectory.duration - 0.1)
        text = _r2r_text(n, rng, hall_words) if narrator.phrasing == "r2r" else n.text
        out.append((round(t, 6), text, n.model_dump(mode="json") | {"t": round(t, 6), "text": text}))
    return sorted(out, key=lambda x: x[0])


def write_variant(base: Path, folder: Path, utterances: list[tuple[float, str, dict]]) -> Path:
    """``base`` with its utterance events replaced by ``utterances`` (same other events, time order kept)."""
    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    for ln in (base / "tour.jsonl").read_text().splitlines():
        ev = json.loads(ln)
        if ev["type"] != "utterance":
            rows.append((float(ev["t"]), _TYPE_ORDER.get(ev["type"], 0), ln))
    rows += [(t, 3, json.dumps({"t": t, "type": "utterance", "text": text}, separators=(",", ":")))
             for t, text, _ in utterances]
    rows.sort(key=lambda r: (r[0], r[1]))
    (folder / "tour.jsonl").write_text("\n".join(r[2] for r in rows) + "\n")
    (folder / "narration_truth.jsonl").write_text("".join(json.dumps(u[2]) + "\n" for u in utterances))
    for name in ("truth.jsonl", "floor.json", "floor.png", "rooms.png"):
        if (base / name).exists() and not (folder / name).exists():
            shutil.copy(base / name, folder / name)
    return folder


# --- mapping ------------------------------------------------------------------------------------------------


class GroundingRecorder:
    """Observer: for every ClauseGrounded, the grounded particle's referent regions with their P(Φ = 1) and each
    region's majority true room at that moment (the latest grounding per particle, utterance and clause kept)."""

    def __init__(self, truth) -> None:  # type: ignore[no-untyped-def]
        self.mapper: SemanticGraphMapper | None = None
        self.truth = truth
        self._room: dict[int, str] = {}  # node → true region, from the node's time
        self.latest: dict[tuple[int, str, int], dict] = {}

    def room_of(self, node: int) -> str:
        if node not in self._room:
            assert self.mapper is not None
            self._room[node] = self.truth.at(self.mapper.nodes[node].t).region
        return self._room[node]

    def __call__(self, event: MapperEvent) -> None:
        if not isinstance(event, ClauseGrounded) or self.mapper is None:
            return
        p = next(q for q in self.mapper.particles if q.id == event.particle)
        regions = []
        for r, rho in event.regions:
            room = Counter(self.room_of(i) for i in p.topology.members.get(r, [])).most_common(1)
            regions.append((room[0][0] if room else None, float(rho)))
        self.latest[(event.particle, event.key, event.clause_index)] = {
            "label": event.label, "skipped": event.skipped, "regions": regions,
            "egocentric": event.clause.relation is None}


def _cache(job: dict) -> Path:
    """Where a finished run of ``job`` is kept (the tour folder, keyed by language on/off and overrides; not by
    the code: empty ``--tours`` after changing the mapper)."""
    key = json.dumps([job["language"], job.get("overrides", {}), bool(job.get("diagnose"))], sort_keys=True)
    return Path(job["tour"]) / f"run_{hashlib.sha256(key.encode()).hexdigest()[:12]}.json"


def run_one(job: dict) -> dict:
    """Map one tour folder (language on or off) and score it; with ``diagnose`` record the groundings. A run kept
    in the tour folder by an earlier call with the same job is reused (``--tours`` is a cache)."""
    cached = _cache(job)
    if cached.exists():
        return json.loads(cached.read_text())
    out = _run(job)
    cached.write_text(json.dumps(out))
    return out


def _run(job: dict) -> dict:
    tour = Path(job["tour"])
    language = LanguageConfig(enabled=job["language"], **job.get("overrides", {}))
    cfg = SemmapConfig(particles=ParticleConfig(count=10, seed=job["seed"]), language=language)
    truth = read_truth(tour / "truth.jsonl")
    recorder = GroundingRecorder(truth)
    observers = [recorder] if job.get("diagnose") and job["language"] else []
    mapper = SemanticGraphMapper(cfg, observers=observers)
    recorder.mapper = mapper
    for event in open_events(tour):
        mapper.push(event)
    mapper.finish()
    m = evaluate_map(semantic_map(mapper, input_digest=input_digest(input_files(tour))), truth)
    acc = {c.category: c.semantic_accuracy for c in m.by_category} | {"_all": m.semantic_accuracy}
    out = {"building": job["building"], "seed": job["seed"], "narrator": job.get("narrator"), "accuracy": acc,
           "arm": job.get("arm", "after")}
    if observers:
        out["diagnosis"] = diagnose(recorder, mapper, tour, truth)
    return out


def diagnose(recorder: GroundingRecorder, mapper: SemanticGraphMapper, tour: Path, truth) -> dict:  # type: ignore[no-untyped-def]
    """Where each utterance's label mass went at its latest grounding, averaged over the particles grounded then
    (particle ids change at resampling, so no single lineage holds every grounding): on the true referent, on
    other rooms by their true category, skipped; egocentric and allocentric apart. ``wrong_category`` sums the
    mass on rooms whose category is not the referent's (what can lower the category accuracy)."""
    lines = [json.loads(x) for x in (tour / "narration_truth.jsonl").read_text().splitlines() if x.strip()]
    cat = {room["id"]: room["category"] for room in json.loads((tour / "floor.json").read_text())["rooms"]}
    mapped = {rec.region for rec in truth.records}
    by_key: dict[tuple[str, int], list[dict]] = defaultdict(list)
    for (_, key, ci), g in sorted(recorder.latest.items()):
        if key.startswith("utterance:"):
            by_key[(key, ci)].append(g)
    totals: dict[str, dict[str, float]] = {"egocentric": defaultdict(float), "allocentric": defaultdict(float)}
    per: list[dict] = []
    for (key, _), gs in sorted(by_key.items()):
        ln = lines[int(key.split(":")[1])]
        kind = "egocentric" if gs[0]["egocentric"] else "allocentric"
        right = float(np.mean([sum(rho for room, rho in g["regions"] if room == ln["referent"]) for g in gs]))
        wrong: dict[str, float] = defaultdict(float)
        for g in gs:
            for room, rho in g["regions"]:
                if room != ln["referent"]:
                    wrong[cat.get(room, "none")] += rho / len(gs)
        skipped = float(np.mean([g["skipped"] is not None for g in gs]))
        totals[kind]["utterances"] += 1
        totals[kind]["skipped"] += skipped
        totals[kind]["on_referent"] += right
        totals[kind]["wrong_category"] += sum(v for c, v in wrong.items() if c != cat.get(ln["referent"]))
        totals[kind]["referent_unmapped"] += ln["referent"] not in mapped
        for c, v in wrong.items():
            totals[kind][f"wrong:{c}"] += v
        # per particle: (largest P(Φ=1), total mass, mass on the referent, mass on rooms of another category than
        # the referent's)
        each = [[max((rho for _, rho in g["regions"]), default=0.0), sum(rho for _, rho in g["regions"]),
                 sum(rho for room, rho in g["regions"] if room == ln["referent"]),
                 sum(rho for room, rho in g["regions"] if cat.get(room) != cat.get(ln["referent"]))] for g in gs]
        per.append({"groundings": [[round(x, 4) for x in e] for e in each], "key": key, "text": ln["text"], "relation": ln["relation"], "referent_category": cat.get(ln["referent"]),
                    "referent_mapped": ln["referent"] in mapped,
                    "on_referent": round(right, 3), "wrong": {c: round(v, 3) for c, v in wrong.items()},
                    "skipped": skipped, "particles": len(gs)})
    return {"totals": {k: dict(v) for k, v in totals.items()}, "utterances": per}


def _table(results: list[dict], without: dict, utter: dict, narrators: list[str], arm: str) -> dict:
    """Per narrator: :func:`summarise` of its runs in ``arm`` against the without-language runs, with the per-tour
    gains, utterances per visited room and the accuracies with and without."""
    table = {}
    for name in narrators:
        runs = {(r["building"], r["seed"]): r for r in results if r["narrator"] == name and
                r.get("arm", "after") == arm and (r["building"], r["seed"]) in without}
        if not runs:
            continue
        gains = {k: tour_gain(r["accuracy"], without[k]) for k, r in runs.items()}
        n_u = [utter[(b, s, name)] for b, s in runs]
        table[name] = summarise(gains) | {
            "narrator": NARRATORS[name].__dict__,
            "per_tour": {f"{b}/{s}": round(g, 2) for (b, s), g in sorted(gains.items())},
            "utterances_per_visit": float(np.mean([u / max(v, 1) for u, v in n_u])),
            "accuracy_with": float(np.mean([r["accuracy"]["_all"] for r in runs.values()])),
            "accuracy_without": float(np.mean([without[k]["_all"] for k in runs]))}
    return table


def _markdown(table: dict) -> list[str]:
    """One arm's table and its per-tour gains (markdown lines)."""
    md = ["| narrator | utt./visit | mean gain | per seed | worst tour | worst building | negative tours | acc. with / without |",
          "|---|---|---|---|---|---|---|---|"]
    for name, t in table.items():
        md.append(f"| {name} | {t['utterances_per_visit']:.2f} | {t['mean']:+.1f} | "
                  f"{', '.join(f'{v:+.1f}' for v in t['per_seed'].values())} | "
                  f"{t['worst_tour']['building']}/{t['worst_tour']['seed']} {t['worst_tour']['gain']:+.1f} | "
                  f"{t['worst_building']['building']} {t['worst_building']['gain']:+.1f} | {len(t['negative'])} | "
                  f"{100 * t['accuracy_with']:.1f} / {100 * t['accuracy_without']:.1f} |")
    md += ["", "Gain per tour (points):", ""]
    md += [f"- {name}: " + ", ".join(f"{k} {v:+.1f}" for k, v in t["per_tour"].items()) for name, t in table.items()]
    return md


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--buildings", default=",".join(BUILDINGS))
    ap.add_argument("--seeds", default=",".join(map(str, SEEDS)))
    ap.add_argument("--narrators", default=",".join(NARRATORS))
    ap.add_argument("--order", choices=["tour", "narrator"], default="narrator",
                    help="run the jobs narrator by narrator (every tour's without run first) or tour by tour")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=JSON", help="LanguageConfig override")
    ap.add_argument("--before", action="append", default=[], metavar="FIELD=JSON",
                    help="also map every narrator with these overrides on top of --set (the before arm)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tours", type=Path, default=Path("/tmp/semmap_narrator_tours"))
    ap.add_argument("--without-from", type=Path, default=None, help="reuse the without-language runs of this file")
    ap.add_argument("--diagnose", action="store_true")
    ap.add_argument("--with-only", action="store_true", help="map with language only (groundings for --diagnose)")
    ap.add_argument("--cached-only", action="store_true", help="report only the runs already kept in --tours")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    buildings, seeds = args.buildings.split(","), [int(s) for s in args.seeds.split(",")]
    narrators = args.narrators.split(",")
    overrides = {k: json.loads(v) for k, v in (a.split("=", 1) for a in args.set)}
    before = overrides | {k: json.loads(v) for k, v in (a.split("=", 1) for a in args.before)}
    LanguageConfig(**before)
    arms = {"after": overrides} | ({"before": before} if args.before else {})
    r2r = check_r2r(data_root()) if any(NARRATORS[n].phrasing == "r2r" for n in narrators) else {}
    jobs, utter = [], {}
    for b in buildings:
        for s in seeds:
            base = args.tours / f"{b.replace(':', '')}_{s}" / "base"
            tour = base_tour(base, b, s)
            if args.without_from is None and not args.with_only:
                jobs.append({"tour": str(base), "building": b, "seed": s, "language": False})
            for name in narrators:
                rng = np.random.default_rng([s, sum(map(ord, b)), sum(map(ord, name))])
                us = narrate_variant(tour, NARRATORS[name], rng)
                utter[(b, s, name)] = (len(us), len(tour.trajectory.stops))
                folder = write_variant(base, args.tours / f"{b.replace(':', '')}_{s}" / name, us)
                for arm, over in arms.items():
                    jobs.append({"tour": str(folder), "building": b, "seed": s, "language": True, "narrator": name,
                                 "overrides": over, "diagnose": args.diagnose, "arm": arm})
    if args.order == "narrator":
        jobs.sort(key=lambda j: -1 if j.get("narrator") is None else narrators.index(j["narrator"]))
    if args.cached_only:
        jobs = [j for j in jobs if _cache(j).exists()]
    results: list[dict] = []
    with ProcessPoolExecutor(args.workers) as pool:
        for r in pool.map(run_one, jobs):
            results.append(r)
            arm = f" {r.get('arm', 'after')}" if r["narrator"] and args.before else ""
            print(f"{r['building']}/{r['seed']} {r['narrator'] or 'without'}{arm}: {r['accuracy']['_all']:.3f}", flush=True)
    without = {(r["building"], r["seed"]): r["accuracy"] for r in results if r["narrator"] is None}
    if args.without_from is not None:
        prev = json.loads(args.without_from.read_text())
        without = {(r["building"], r["seed"]): r["accuracy"] for r in prev["runs"] if r["narrator"] is None}
        results += [r for r in prev["runs"] if r["narrator"] is None]
    tables = {arm: _table(results, without, utter, narrators, arm) for arm in arms}
    table = tables["after"]
    report = {"buildings": buildings, "seeds": seeds, "language_overrides": overrides, "particles": 10,
              "r2r_frame_counts": r2r, "narrators": table, "runs": results}
    if args.before:
        report["before_overrides"] = before
        report["narrators_before"] = tables["before"]
    if args.with_only:
        write_results(args.out, {"runs": results})
        return
    write_results(args.out, report)
    md = _markdown(table) if not args.before else (
        [f"After (`{json.dumps(overrides)}`):", ""] + _markdown(table) +
        ["", f"Before (`{json.dumps(before)}`):", ""] + _markdown(tables["before"]) +
        ["", "Gain per tour, before → after (points):", ""] +
        [f"- {name}: " + ", ".join(f"{k} {tables['before'][name]['per_tour'][k]:+.1f} → {v:+.1f}"
                                    for k, v in t["per_tour"].items()) for name, t in table.items()])
    text = "\n".join(md)
    print(text)
    write_results(args.out.with_suffix(".md"), "# Language gain under varied narrators\n\n" + text + "\n")


if __name__ == "__main__":
    main()
