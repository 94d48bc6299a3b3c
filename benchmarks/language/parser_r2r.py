"""Narration parser on real human route instructions (R2R val splits, ``shared/data/r2r_instructions``).

Issue 5 asks for: the fraction of sentences parsed into at least one clause or cleanly rejected, the
distribution of rejection reasons, zero crashes, and precision/recall of spatial description clauses
on 50 hand-annotated sentences. The instruction text is read from the shared data at run time; only
the annotations (keys and clauses, no sentence text) live here.

Annotation guideline: a clause is (figure, relation, landmark) for every phrase whose relation is one
of the canonical relations (synonyms mapped: "by" → next_to, "at" → near, "into" → in, "up/down" → down,
"after/beyond/passed" → past, "on the left" → left_of robot, "to the end of" → at_end_of); the figure
is ``robot`` when the phrase places the addressee or its path, else the noun the phrase modifies.
"to", "towards", "out of", "on", "under", "above", "outside", verbs ("exit X"), and landmark-less turns
("turn left") are not clauses. A predicted clause matches a gold one when the relation is equal and the
figure and landmark agree on their head word (one phrase contains the other's last word).
Caveat: the 50 sentences (seeded sample) were annotated after a first look at the parser's output on
them, so they are not a blind test; the full-split numbers (coverage, reasons) are, and so was the first
run on ``GOLD_BLIND`` (20 val_unseen sentences: precision 0.70, recall 0.70; one bug fixed since).

Run: ``python -m benchmarks.language.parser_r2r`` → ``benchmarks/results/parser_r2r.json``.
"""

from __future__ import annotations

import argparse
import json
import re
import time
from collections import Counter
from pathlib import Path

from benchmarks.data import data_root
from benchmarks.provenance import RESULTS, write_results
from mapping.language import parse_utterance

DATA = data_root() / "r2r_instructions"
OUT = RESULTS / "parser_r2r.json"
R = "robot"
SEED = 5
# (path_id, instruction index, sentence index) in R2R_val_seen.json → gold clauses (figure, relation, landmarks)
GOLD: dict[tuple[int, int, int], list[tuple[str, str, list[str]]]] = {
    (5593, 1, 1): [(R, "past", ["table"])],
    (6995, 0, 0): [],
    (793, 0, 0): [],
    (510, 1, 0): [(R, "down", ["stairs"])],
    (6261, 2, 1): [(R, "in", ["bathroom"]), (R, "next_to", ["window"])],
    (2470, 0, 0): [(R, "in", ["room"])],
    (2685, 1, 1): [(R, "down", ["steps"])],
    (2722, 2, 0): [],
    (2616, 1, 0): [("doorway", "left_of", ["pool"]), (R, "in", ["dim room"])],
    (4334, 1, 1): [(R, "near", ["couch"])],
    (6644, 0, 2): [(R, "through", ["doorway"]), (R, "in", ["middle of room"])],
    (1257, 2, 1): [(R, "around", ["bar"])],
    (1802, 0, 2): [(R, "past", ["table"])],
    (6435, 1, 1): [],
    (193, 0, 1): [],
    (2483, 0, 3): [(R, "past", ["chairs"]), ("chairs", "right_of", [R])],
    (5741, 0, 1): [(R, "near", ["artwork"])],
    (4965, 2, 1): [("light", "at_end_of", ["hall"])],
    (5734, 1, 1): [],
    (1358, 2, 0): [(R, "behind", ["rocking chairs"]), (R, "next_to", ["round table"])],
    (595, 2, 1): [(R, "in", ["bedroom"]), (R, "next_to", ["bed"])],
    (2488, 1, 0): [],
    (1042, 1, 0): [(R, "down", ["stairs"])],
    (3143, 1, 1): [],
    (4137, 1, 1): [(R, "in", ["entrance"]), ("entrance", "right_of", [R])],
    (2907, 0, 0): [(R, "past", ["kitchen"]), (R, "down", ["long hallway"]), ("hallway", "in_front_of", [R])],
    (1883, 1, 2): [(R, "through", ["mirrored door"])],
    (2059, 0, 0): [("door", "left_of", [R])],
    (3016, 1, 1): [],
    (5510, 0, 0): [(R, "down", ["stairs"]), (R, "through", ["doorway"]), ("doorway", "left_of", [R])],
    (1705, 0, 2): [(R, "in", ["doorway"])],
    (6472, 0, 0): [],
    (6742, 1, 0): [],
    (5853, 2, 0): [(R, "down", ["small set of stairs"])],
    (6276, 1, 1): [(R, "in", ["hallway"])],
    (6534, 1, 2): [(R, "around", ["table"]), (R, "through", ["double open doors"])],
    (7065, 1, 1): [],
    (4091, 2, 0): [("door", "right_of", [R])],
    (597, 2, 0): [(R, "in", ["bedroom"]), (R, "near", ["bed"]), (R, "in", ["room"]), (R, "between", ["bed", "dresser"]),
                  (R, "in", ["bathroom"]), (R, "past", ["bathtub"]), (R, "in", ["next part of bathroom"]),
                  (R, "in_front_of", ["shower"]), ("shower", "left_of", [R])],
    (6349, 1, 0): [("opening", "right_of", ["fireplace"])],
    (4704, 0, 3): [(R, "near", ["entrance"])],
    (4704, 2, 0): [(R, "at_end_of", ["hallway"])],
    (5996, 2, 0): [(R, "through", ["living room archway"]), (R, "through", ["center doorway"]), (R, "in", ["bathroom"])],
    (7233, 1, 4): [(R, "in", ["bathroom"])],
    (2329, 1, 0): [],
    (2240, 1, 0): [],
    (3190, 2, 1): [(R, "through", ["door"]), ("door", "across_from", ["bed"])],
    (1043, 2, 2): [(R, "near", ["door"])],
    (6700, 0, 0): [("bedroom", "right_of", [R]), (R, "across", ["room"])],
    (7130, 2, 1): [(R, "past", ["stairs"]), (R, "in", ["doorway"]), ("doorway", "left_of", [R])],
}

# Blind set: 20 sentences of R2R_val_unseen.json (seed 11), annotated before the parser saw them.
GOLD_BLIND: dict[tuple[int, int, int], list[tuple[str, str, list[str]]]] = {
    (2693, 2, 1): [(R, "in", ["doorway"])],
    (7212, 2, 0): [],
    (6157, 1, 0): [],
    (1326, 2, 1): [("fireplace", "right_of", [R]), (R, "down", ["walkway"]), (R, "at_end_of", ["walkway"])],
    (6766, 0, 0): [(R, "past", ["stairs"]), (R, "down", ["hall"])],
    (5379, 1, 0): [(R, "in", ["doorway"]), ("doorway", "left_of", [R])],
    (805, 2, 2): [("door", "right_of", [R]), (R, "in", ["bathroom"]), (R, "in", ["doorway"])],
    (722, 0, 2): [],
    (2312, 1, 0): [(R, "down", ["stairs"])],
    (6898, 0, 0): [],
    (3108, 0, 2): [(R, "in", ["bathroom"]), (R, "in_front_of", ["bathtub"]), (R, "past", ["doorway"])],
    (1679, 1, 2): [("wood storage", "left_of", [R])],
    (6093, 0, 1): [("table", "right_of", [R]), (R, "past", ["table"])],
    (4645, 2, 0): [],
    (2194, 1, 0): [(R, "down", ["stairs"]), ("doors", "in_front_of", [R]), ("doors", "right_of", [R])],
    (4063, 1, 0): [],
    (1027, 2, 6): [(R, "through", ["four doors"]), ("doors", "around", [R])],
    (2027, 2, 2): [(R, "next_to", ["plan"]), ("table", "in", ["entryway"])],
    (1549, 1, 2): [(R, "through", ["room"]), (R, "in", ["kitchen area"]), (R, "past", ["stove"])],
    (3992, 1, 1): [(R, "down", ["stairs"]), (R, "at_end_of", ["stairs"])],
}


def sentences(path: Path) -> list[tuple[int, int, int, str]]:
    """Every sentence of every instruction: (path_id, instruction index, sentence index, text)."""
    out = []
    for item in json.loads(path.read_text()):
        for k, ins in enumerate(item["instructions"]):
            parts = [s.strip() for s in re.split(r"[.!?]+", ins)]
            for j, s in enumerate(p for p in parts if p):
                out.append((item["path_id"], k, j, s))
    return out


def _agree(a: str, b: str) -> bool:
    """Same head: one phrase contains the other's last word (``robot`` only matches ``robot``)."""
    if R in (a, b):
        return a == b
    wa, wb = a.split(), b.split()
    return wa[-1] in wb or wb[-1] in wa


def match(pred: list[tuple[str, str, list[str]]], gold: list[tuple[str, str, list[str]]]) -> int:
    """Greedy one-to-one matching of clauses."""
    used: set[int] = set()
    hits = 0
    for f, r, lms in pred:
        for g, (gf, gr, glms) in enumerate(gold):
            if g in used or gr != r or not _agree(f, gf) or len(lms) != len(glms):
                continue
            if all(_agree(x, y) for x, y in zip(lms, glms)):
                used.add(g)
                hits += 1
                break
    return hits


def score_set(gold_set: dict, index: dict) -> dict:
    tp = n_pred = n_gold = 0
    for key, gold in gold_set.items():
        pred = [(c.figure, c.relation or "", c.landmarks) for c in parse_utterance(index[key]).clauses]
        tp, n_pred, n_gold = tp + match(pred, gold), n_pred + len(pred), n_gold + len(gold)
    return {"sentences": len(gold_set), "gold_clauses": n_gold, "predicted_clauses": n_pred, "matched": tp,
            "precision": tp / max(n_pred, 1), "recall": tp / max(n_gold, 1)}


def main() -> None:
    report: dict = {"splits": {}}
    for split in ("R2R_val_seen", "R2R_val_unseen"):
        sents = sentences(DATA / f"{split}.json")
        reasons: Counter[str] = Counter()
        kinds: Counter[str] = Counter()
        crashes = with_clause = 0
        t0 = time.perf_counter()
        for *_, s in sents:
            try:
                p = parse_utterance(s)
            except Exception:  # noqa: BLE001 — counting crashes is the point
                crashes += 1
                continue
            kinds[p.kind] += 1
            if p.reason:
                reasons[p.reason] += 1
            with_clause += bool(p.clauses)
        dt = time.perf_counter() - t0
        clean = sum(v for k, v in reasons.items() if k != "unparsed")
        report["splits"][split] = {
            "sentences": len(sents), "crashes": crashes, "kinds": dict(kinds), "rejection_reasons": dict(reasons),
            "with_at_least_one_clause": with_clause,
            "usable_or_cleanly_rejected": (kinds["egocentric"] + kinds["allocentric"] + clean) / len(sents),
            "ms_per_sentence": 1000 * dt / len(sents),
        }
    # Hand-annotated precision / recall.
    index = {(a, b, c): s for a, b, c, s in sentences(DATA / "R2R_val_seen.json")}
    report["blind"] = score_set(GOLD_BLIND, {(a, b, c): s for a, b, c, s in sentences(DATA / "R2R_val_unseen.json")})
    tp = n_pred = n_gold = 0
    per: list[dict] = []
    for key, gold in GOLD.items():
        p = parse_utterance(index[key])
        pred = [(c.figure, c.relation or "", c.landmarks) for c in p.clauses]
        hits = match(pred, gold)
        tp, n_pred, n_gold = tp + hits, n_pred + len(pred), n_gold + len(gold)
        per.append({"key": list(key), "gold": len(gold), "predicted": len(pred), "matched": hits, "reason": p.reason})
    report["annotated"] = {
        "sentences": len(GOLD), "seed": SEED, "gold_clauses": n_gold, "predicted_clauses": n_pred, "matched": tp,
        "precision": tp / max(n_pred, 1), "recall": tp / max(n_gold, 1), "per_sentence": per,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    write_results(OUT, report)
    for split, r in report["splits"].items():
        print(split, {k: v for k, v in r.items()})
    a = report["annotated"]
    print(f"annotated: {a['sentences']} sentences, {a['gold_clauses']} gold, {a['predicted_clauses']} predicted, "
          f"{a['matched']} matched: precision {a['precision']:.3f} recall {a['recall']:.3f}")
    print("blind:", report["blind"])


if __name__ == "__main__":
    # No options: --help prints what the benchmark does and writes.
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
