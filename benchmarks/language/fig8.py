"""The Fig. 8 count (ICRA 2014 §V, Fig. 8) of one mapped tour, shared by the language benchmarks and the varied bed.

A Fig. 8 case is an allocentric map-frame utterance none of whose landmarks the tour's narration names
egocentrically ("the kitchen is down the hall", the hall never labelled). The referent is *mapped* when some node of
the map lies in the true referent room; the case is a hit (*named label first*) when the referent's word is the most
likely label of the ML particle's region holding most of those nodes. The count is named-first ÷ mapped.

:func:`miss_cause` sorts a case that is not a hit into one cause, read off the ML particle's final map (no observer
needed), in this order: ``referent_unentered`` (no node in the referent room; ``..._candidate`` when a candidate
region lies in it: ``language.candidate_regions``), ``region_shared`` (the referent's region is mostly another
room's nodes), ``landmark_ambiguous`` (a landmark word names more than one room of the tour, or a landmark room has
no node), ``label_lost`` (the utterance put a label factor on the referent's region, yet another label is first
there: appearance and the other factors outweigh it) and ``not_grounded_on_referent`` (no factor of this utterance
on the referent's region: the clause abstained or went elsewhere).

:func:`clause_diagnosis` says, per mapped case, why the clause attached nothing on the referent's region, from the
ML particle's last grounding of it and its terms recomputed there with its own factors taken out (the grounding's
own :func:`~mapping.language.grounding.allocentric_terms`; nothing of the mapper is changed), first that holds
(:data:`ATTACH_CAUSES`): ``attached`` (a factor on the referent's region), ``skipped_<reason>`` (the clause was
skipped before any candidate was scored: an unknown word, no landmark candidate), ``referent_not_candidate`` (the
referent's region is beyond ``language.radius`` of the robot, or is the robot's own region), ``landmark_unmapped``
(a landmark room has no node), ``landmark_missed`` (no kept landmark candidate is a region of the landmark room),
``landmark_ambiguous`` (it is, with less than half of the candidates' weight), ``geometry`` (another region has a
higher Φ than the referent's: the relation, measured from the landmarks as grounded, points elsewhere),
``threshold`` (the referent's region is the likeliest referent, below ``language.abstain_below``), ``other``.
Whatever the cause, ``geometry_true_landmark`` says whether the relation measured from the true landmark room's
region alone ranks the referent first, and ``labels_tie`` whether the referent region's top labels tie
(synonyms of one category and no factor of either word: the label distribution cannot order them).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np

from mapping.io.truth import Truth
from mapping.language.labels import resolve_label

#: A referent region is shared when the referent room's nodes are less than this share of it.
SHARED_BELOW = 0.5
#: :func:`clause_diagnosis`'s causes, in the order they are tested.
ATTACH_CAUSES = ("attached", "skipped", "referent_not_candidate", "landmark_unmapped", "landmark_missed",
                 "landmark_ambiguous", "geometry", "threshold", "other")
#: Two label probabilities tie when they differ by less than this share of the larger.
TIE = 1e-9
CAUSES = ("referent_unentered", "referent_unentered_candidate", "region_shared", "landmark_ambiguous", "label_lost",
          "not_grounded_on_referent")


def is_case(line: dict[str, Any], labelled: set[str], *, every: bool = False) -> bool:
    """Whether narration-truth ``line`` is a Fig. 8 case given the rooms named egocentrically (``labelled``);
    ``every``: whether it is allocentric at all (any frame, landmarks labelled or not)."""
    if line["kind"] != "allocentric":
        return False
    return every or (line["frame"] == "map" and not any(lm in labelled for lm in line["landmarks"]))


def fig8_cases(mapper, lines: list[dict[str, Any]], truth: Truth, *,  # type: ignore[no-untyped-def]
               every: bool = False) -> list[dict[str, Any]]:
    """One record per Fig. 8 case (``every``: per allocentric utterance, :func:`is_case`) of ``lines`` (the
    narration truth of the utterances the mapper heard, in order) on
    ``mapper``'s ML particle: ``index`` (the utterance's index, its key ``utterance:INDEX``), ``line``, ``mapped``,
    ``named_first``, ``category_first``, ``landmark_categories``, ``referent_labelled`` (the referent also named
    egocentrically), ``landmarks_mapped``, and for mapped ones ``region`` (the ML region holding most of the
    referent's nodes), its ``purity`` (the referent's share of its nodes) and ``top_label``."""
    labelled = {ln["referent"] for ln in lines if ln["kind"] == "egocentric"}
    p = mapper.ml_particle()
    node_region = [truth.at(n.t).region for n in mapper.nodes]
    out: list[dict[str, Any]] = []
    for index, ln in enumerate(lines):
        if not is_case(ln, labelled, every=every):
            continue
        nodes = [i for i, r in enumerate(node_region) if r == ln["referent"]]
        rec: dict[str, Any] = {
            "index": index, "line": ln, "mapped": bool(nodes), "named_first": False, "category_first": False,
            "landmark_categories": sorted({rec.category for rec in truth.records if rec.region in ln["landmarks"]}),
            "referent_labelled": ln["referent"] in labelled,
            "landmarks_mapped": all(lm in node_region for lm in ln["landmarks"])}
        out.append(rec)
        if not nodes:
            continue
        regions = [p.topology.region_of[i] for i in nodes]
        region = max(set(regions), key=regions.count)
        lab = resolve_label(p.semantics, ln["referent_label"])
        dist = p.semantics.label_distribution(region)
        members = p.topology.members[region]
        rec["named_first"] = bool(lab is not None and int(np.argmax(dist)) == lab.index)
        cat = truth.at(mapper.nodes[nodes[0]].t).category
        rec["category_first"] = bool(
            p.semantics.categories[int(np.argmax(p.semantics.category_distribution(region)))] == cat)
        rec |= {"region": int(region), "purity": sum(node_region[i] == ln["referent"] for i in members) / len(members),
                "top_label": p.semantics.labels[int(np.argmax(dist))]}
    return out


def miss_cause(mapper, case: dict[str, Any], labels: dict[str, str], *,  # type: ignore[no-untyped-def]
               candidate_rooms: set[str] = frozenset()) -> str | None:  # type: ignore[assignment]
    """The cause of a Fig. 8 case that is not a hit (None for a hit; the order of the module docstring). ``labels``:
    true room → the guide's word for it; ``candidate_rooms``: the true rooms a candidate region of the ML particle
    lies in."""
    if case["named_first"]:
        return None
    ln = case["line"]
    if not case["mapped"]:
        return "referent_unentered_candidate" if ln["referent"] in candidate_rooms else "referent_unentered"
    if case["purity"] < SHARED_BELOW:
        return "region_shared"
    words = Counter(labels.values())
    if not case["landmarks_mapped"] or any(words[w] > 1 for w in ln["landmark_labels"]):
        return "landmark_ambiguous"
    p = mapper.ml_particle()
    key = f"utterance:{case['index']}"
    if any(k == key for n in p.topology.members[case["region"]] for k, _ in p.semantics.labels_at(n)):
        return "label_lost"
    return "not_grounded_on_referent"


def tour_fig8(mapper, lines: list[dict[str, Any]], truth: Truth, labels: dict[str, str], *,  # type: ignore[no-untyped-def]
              room_of: Callable[[tuple[float, float]], str | None] | None = None) -> dict[str, Any]:
    """A tour's Fig. 8 figure: ``cases``, ``mapped``, ``named_first``, ``fraction`` (named first ÷ mapped, None
    without mapped cases), ``misses`` (cause → count over every case not a hit, unmapped ones included) and
    ``unentered_candidate_named_first``; ``clauses`` (:func:`clause_diagnosis` of every mapped case) and
    ``attach_causes`` (their causes counted); ``all_allocentric``: the same over every allocentric utterance (robot
    frame and labelled landmarks too). ``room_of`` (truth-frame point → true room) places the ML particle's
    candidate regions, when it has any."""
    candidate_rooms: set[str] = set()
    candidate_words: set[tuple[str, str]] = set()  # (true room, a candidate's most likely label) pairs
    if room_of is not None and mapper.narration is not None:
        from benchmarks.language.candidate_regions import to_truth
        from mapping.candidate_regions import candidate_beliefs

        p = mapper.ml_particle()
        beliefs = candidate_beliefs(p, mapper.narration)
        if beliefs:
            est = p.est[: len(mapper.nodes), :2]
            true = np.array([[truth.at(n.t).x, truth.at(n.t).y] for n in mapper.nodes])
            labels_ = p.semantics.labels
            for b in beliefs:
                if (r := room_of(to_truth(est, true, b.region.centroid))) is not None:
                    candidate_rooms.add(r)
                    if b.labels:  # without a clause's factor the belief is flat: its argmax is no label heard
                        candidate_words.add((r, labels_[int(np.argmax(b.label))]))
    cases = fig8_cases(mapper, lines, truth)
    out = _count(mapper, cases, labels, candidate_rooms, candidate_words)
    # per mapped case: why its clause attached nothing on the referent's region (clause_diagnosis)
    out["clauses"] = [d for c in cases if (d := clause_diagnosis(mapper, c, truth)) is not None]
    out["attach_causes"] = dict(Counter(d["cause"] for d in out["clauses"]))
    out["all_allocentric"] = _count(mapper, fig8_cases(mapper, lines, truth, every=True), labels, candidate_rooms,
                                    candidate_words)
    return out


def _count(mapper, cases: list[dict[str, Any]], labels: dict[str, str], candidate_rooms: set[str],  # type: ignore[no-untyped-def]
           candidate_words: set[tuple[str, str]]) -> dict[str, Any]:
    mapped = sum(c["mapped"] for c in cases)
    hits = sum(c["named_first"] for c in cases)
    misses = Counter(miss_cause(mapper, c, labels, candidate_rooms=candidate_rooms) for c in cases)
    misses.pop(None, None)
    unentered = [c["line"] for c in cases if not c["mapped"]]
    return {"cases": len(cases), "mapped": mapped, "named_first": hits, "fraction": hits / mapped if mapped else None,
            "misses": {k: misses.get(k, 0) for k in CAUSES},
            # the unentered referents counted on the candidate regions (language.candidate_regions): a candidate in
            # the referent room whose own belief has the named label first
            "unentered_candidate_named_first": sum((ln["referent"], ln["referent_label"]) in candidate_words
                                                   for ln in unentered)}


def tour_labels(tour) -> dict[str, str]:  # type: ignore[no-untyped-def]
    """True room id → the guide's word for it on a simulated ``tour`` (``mapping.simulation``'s ``Tour``)."""
    return {room.id: label for room, label in zip(tour.floor.rooms, tour.labels, strict=True)}


def truth_room_of(tour) -> Callable[[tuple[float, float]], str | None]:  # type: ignore[no-untyped-def]
    """Truth-frame point → the true room under it (None on walls) on a simulated ``tour``."""
    x0, y0, t0 = (float(v) for v in tour.start_pose[:3])
    c, s = np.cos(t0), np.sin(t0)

    def room(xy: tuple[float, float]) -> str | None:
        k = int(tour.floor.region_at(np.array([[x0 + c * xy[0] - s * xy[1], y0 + s * xy[0] + c * xy[1]]]))[0])
        return tour.floor.rooms[k].id if k >= 0 else None

    return room


def fig8_lines(rows: list[dict[str, Any]], narrators: tuple[str, ...]) -> list[str]:
    """Markdown of the rows' ``fig8_<narrator>`` fields (``benchmarks.mapping.varied_tours``): per narrator, every
    tour's named-first ÷ mapped and its misses by cause, the pooled count, the mean of the tours' fractions and the
    worst tour; for the Fig. 8 cases proper, then for every allocentric utterance."""
    out: list[str] = []
    for title, part in (("allocentric map-frame utterances with never-labelled landmarks (Fig. 8 proper)", None),
                        ("every allocentric utterance (robot frame and labelled landmarks too)", "all_allocentric")):
        out += ["", f"## Fig. 8 ({title}): the referent's region with the named label first, of mapped referents "
                "(`benchmarks.language.fig8`)", "",
                "| narrator | variant | building | seed | cases | mapped | named first | % | " + " | ".join(CAUSES) + " |",
                "|---|---|---|---|---|---|---|---|" + "---|" * len(CAUSES)]
        for n in narrators:
            got = [(r, r[f"fig8_{n}"] if part is None else r[f"fig8_{n}"].get(part)) for r in rows
                   if r.get(f"fig8_{n}") is not None]
            got = [(r, f) for r, f in got if f is not None]
            for r, f in got:
                pct = "–" if f["fraction"] is None else f"{100 * f['fraction']:.0f}"
                out.append(f"| {n} | {r['variant']} | {r['building']} | {r['seed']} | {f['cases']} | {f['mapped']} "
                           f"| {f['named_first']} | {pct} | " + " | ".join(str(f["misses"][k]) for k in CAUSES) + " |")
            if not got:
                continue
            tot = {k: sum(f[k] for _, f in got) for k in ("cases", "mapped", "named_first")}
            fr = [(f["fraction"], f"{r['building']}/{r['seed']}") for r, f in got if f["fraction"] is not None]
            miss = {k: sum(f["misses"][k] for _, f in got) for k in CAUSES}
            cand = sum(f.get("unentered_candidate_named_first", 0) for _, f in got)
            blank = "| " + " | " * (len(CAUSES) - 1) + " |"
            out.append(f"| {n} | **pooled ({len(got)} tours)** | | | {tot['cases']} | {tot['mapped']} "
                       f"| {tot['named_first']} | {100 * tot['named_first'] / max(tot['mapped'], 1):.0f} | "
                       + " | ".join(str(miss[k]) for k in CAUSES) + " |")
            if fr:
                worst = min(fr)
                out.append(f"| {n} | mean of tours' % ({len(fr)} with a mapped case); worst tour | | | | | "
                           f"| {100 * float(np.mean([f for f, _ in fr])):.0f}; worst {100 * worst[0]:.0f} ({worst[1]}) "
                           + blank)
            out.append(f"| {n} | unentered referents whose candidate region names the label first | | | | | "
                       f"| {cand} " + blank)
    return out


def _share(dist: np.ndarray, index: int) -> bool:
    """Whether label ``index`` is among the most likely labels of ``dist`` (ties within :data:`TIE`)."""
    return bool(dist[index] >= dist.max() * (1.0 - TIE))


def clause_diagnosis(mapper, case: dict[str, Any], truth: Truth) -> dict[str, Any] | None:  # type: ignore[no-untyped-def]
    """Why the allocentric clause of mapped Fig. 8 ``case`` (:func:`fig8_cases`) attached nothing on the referent's
    region, or that it did (module docstring); None for an unmapped case or an utterance not heard."""
    from mapping.filter.particle import Particle
    from mapping.language import grounding as g

    if not case["mapped"] or mapper.narration is None:
        return None
    key = f"utterance:{case['index']}"
    heard = mapper.narration.heard.get(key)
    if heard is None or not heard.parse.usable:
        return None
    ln, cfg, p = case["line"], mapper.narration.config, mapper.ml_particle()
    region = case["region"]
    node_region = [truth.at(n.t).region for n in mapper.nodes]
    last = heard.groundings.get(p.id, [])
    rho_on = max((gg.regions.get(region, 0.0) for gg in last), default=0.0)
    out: dict[str, Any] = {
        "index": case["index"], "text": ln["text"], "referent_label": ln["referent_label"], "relation": ln["relation"], "referent": ln["referent"],
        "region": region, "skipped": next((gg.skipped for gg in last if gg.skipped), None),
        "attached": {int(r): round(float(v), 3) for gg in last for r, v in gg.regions.items()},
        "rho_on_referent": round(float(rho_on), 3), "named_first": case["named_first"],
        "category_first": case["category_first"], "referent_labelled": case["referent_labelled"]}
    # The clause's terms on the ML particle with this utterance's own factors out (as its last grounding saw it,
    # but for the later utterances' factors of the final re-grounding).
    q = Particle(id=p.id, topology=p.topology, poses=p.poses, semantics=p.semantics.copy(), est=p.est)
    q.semantics.retract(key)
    space = mapper.narration.free_space
    seen = space.candidates(q.est) if space is not None and cfg.candidate_landmarks else ()  # candidate_landmarks
    ctx = g._Context(q, heard.node, cfg, heard.offset, landmarks=seen)
    clause = next((c for c in heard.parse.clauses if c.relation is not None), None)
    if clause is None:
        return out | {"cause": "other"}
    terms = g.allocentric_terms(q, clause, ctx=ctx, cfg=cfg)
    lm_rooms = [lm for lm in ln["landmarks"]]
    lm_regions = [{q.topology.region_of[i] for i, r in enumerate(node_region) if r == lm} for lm in lm_rooms]
    out["landmarks"] = [[(None if r is None else int(r), round(w, 4)) for r, w in cands] for cands in terms.landmarks]
    out["landmark_rooms_regions"] = [sorted(int(r) for r in rs) for rs in lm_regions]
    found = [sum(w for r, w in cands if r in rs) for cands, rs in zip(terms.landmarks, lm_regions)]
    total = [sum(w for _, w in cands) for cands in terms.landmarks]
    out["landmark_share"] = [round(f / t, 3) if t > 0 else 0.0 for f, t in zip(found, total)]
    is_candidate = region in ctx.regions and not (terms.exclude_current and region == ctx.current)
    out["referent_candidate"] = bool(is_candidate)
    out["candidates"] = len(ctx.regions)
    if terms.phi is not None and is_candidate:
        i = ctx.regions.index(region)
        phi, rho = np.asarray(terms.relation_phi), np.max(np.stack(terms.rho), axis=0)
        out |= {"phi_share": round(float(phi[i] / max(phi.sum(), 1e-12)), 3),
                "phi_rank": int((phi > phi[i]).sum()), "rho": round(float(rho[i]), 3),
                "best_rho": round(float(rho[: len(ctx.mapped)].max()), 3),
                "best_region": int(ctx.regions[int(np.argmax(rho[: len(ctx.mapped)]))])}
        # the relation from the true landmark room's (main) region alone
        if all(rs for rs in lm_regions) and clause.figure != g.ROBOT:
            main = [max(rs, key=lambda r: sum(q.topology.region_of[k] == r and node_region[k] == lm
                                              for k in range(len(node_region)))) for rs, lm in zip(lm_regions, lm_rooms)]
            alone = g._referent_scores(ctx, clause.relation, [[(r, 1.0)] for r in main[: len(terms.landmarks)]],
                                       g._halls(ctx) if clause.relation in ("across_from", "between") else [])
            if terms.exclude_current:
                alone = np.where(ctx.ids == ctx.current, 0.0, alone)
            out["geometry_true_landmark"] = bool(alone[i] > 0 and alone[i] >= alone.max() * (1.0 - TIE))
    dist = p.semantics.label_distribution(region)
    lab = resolve_label(p.semantics, ln["referent_label"])
    top = np.flatnonzero(dist >= dist.max() * (1.0 - TIE))
    out["labels_tie"] = [p.semantics.labels[int(k)] for k in top] if len(top) > 1 else []
    out["named_among_top"] = bool(lab is not None and _share(dist, lab.index))
    if rho_on > 0.0:
        cause = "attached"
    elif terms.skipped is not None and terms.skipped != "ambiguous":
        cause = "skipped"
    elif not is_candidate:
        cause = "referent_not_candidate"
    elif not all(rs for rs in lm_regions):
        cause = "landmark_unmapped"
    elif clause.figure != g.ROBOT and any(f <= 0.0 for f in found):
        cause = "landmark_missed"
    elif clause.figure != g.ROBOT and any(s < 0.5 for s in out["landmark_share"]):
        cause = "landmark_ambiguous"
    elif out.get("phi_rank", 0) > 0:
        cause = "geometry"
    elif out.get("rho", 0.0) < cfg.abstain_below:
        cause = "threshold"
    else:
        cause = "other"
    return out | {"cause": cause}


def _clause_named_first(c: dict[str, Any]) -> bool:
    """A :func:`clause_diagnosis` record's named-first (argmax) reading; records made before it was stored derive it
    from the tie (np.argmax takes the first of tied labels, in vocabulary order)."""
    if "named_first" in c:
        return bool(c["named_first"])
    word = c.get("referent_label") or c["text"].split(" is ")[0].removeprefix("the ")
    return bool(c["named_among_top"] and (not c["labels_tie"] or c["labels_tie"][0] == word))


def clause_lines(rows: list[dict[str, Any]], narrator: str) -> list[str]:
    """Markdown of the rows' ``fig8_<narrator>["clauses"]`` (:func:`clause_diagnosis` of every mapped Fig. 8 case):
    per tour, the mapped cases, named first (np.argmax: of tied labels the vocabulary's first), named among the
    most likely labels (a tie holding the heard word counts), the referent's category first (the paper's Fig. 8
    shows the category distribution; – when not stored), the same three over the cases whose landmark rooms are
    all mapped (the paper's case: the landmark in the map, never labelled) and the causes of :data:`ATTACH_CAUSES`;
    then pooled, per seed, and the worst tour."""
    key = f"fig8_{narrator}"
    got = [(r, r[key]["clauses"]) for r in rows if r.get(key) is not None and "clauses" in r[key]]
    if not got:
        return []
    head = ("| building | seed | mapped | named first | named among the top | category first | landmark mapped: "
            "cases / named first / among the top | " + " | ".join(ATTACH_CAUSES) + " |")
    out = ["", f"## Fig. 8 ({narrator}), per mapped case: named first three ways, the paper's case, and why the clause "
           "attached nothing on the referent's region (`benchmarks.language.fig8.clause_diagnosis`)", "", head,
           "|---|---|---|---|---|---|---|" + "---|" * len(ATTACH_CAUSES)]

    def cells(cs: list[dict[str, Any]]) -> list[Any]:
        paper = [c for c in cs if all(c["landmark_rooms_regions"])]
        cat = [c.get("category_first") for c in cs]
        return [len(cs), sum(map(_clause_named_first, cs)), sum(c["named_among_top"] for c in cs),
                "–" if None in cat else sum(map(bool, cat)),
                f"{len(paper)} / {sum(map(_clause_named_first, paper))} / {sum(c['named_among_top'] for c in paper)}",
                *(sum(c["cause"] == k for c in cs) for k in ATTACH_CAUSES)]

    for r, cs in got:
        out.append(f"| {r['building']} | {r['seed']} | " + " | ".join(map(str, cells(cs))) + " |")
    for label, part in ([(f"seed {s}", [cs for r, cs in got if r["seed"] == s]) for s in sorted({r["seed"] for r, _ in got})]
                        + [(f"**pooled ({len(got)} tours)**", [cs for _, cs in got])]):
        out.append(f"| {label} | | " + " | ".join(map(str, cells([c for cs in part for c in cs]))) + " |")
    fr = [(sum(map(_clause_named_first, cs)) / len(cs), f"{r['building']}/{r['seed']}") for r, cs in got if cs]
    if fr:
        worst = min(fr)
        out.append(f"| worst tour (named first) | {worst[1]} | {100 * worst[0]:.0f} % |" + " |" * (4 + len(ATTACH_CAUSES)))
    return out
