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
    ``unentered_candidate_named_first``; ``all_allocentric``: the same over every allocentric utterance (robot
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
    out = _count(mapper, fig8_cases(mapper, lines, truth), labels, candidate_rooms, candidate_words)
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
