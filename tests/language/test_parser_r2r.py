"""The parser on real route instructions (R2R): no crash, clean rejections, annotated precision/recall."""

from __future__ import annotations

from pathlib import Path

from benchmarks.language import parser_r2r
from mapping.language import parse_utterance


def test_r2r_no_crash_and_annotated_precision_recall(shared_data: Path) -> None:
    bench = parser_r2r
    sents = bench.sentences(shared_data / "r2r_instructions" / "R2R_val_seen.json")
    unparsed = 0
    for *_, s in sents:
        p = parse_utterance(s)  # any exception fails the test
        assert p.kind == "rejected" or p.clauses
        unparsed += p.reason == "unparsed"
    assert unparsed / len(sents) < 0.02
    index = {(a, b, c): s for a, b, c, s in sents}
    tp = n_pred = n_gold = 0
    for key, gold in bench.GOLD.items():
        pred = [(c.figure, c.relation or "", c.landmarks) for c in parse_utterance(index[key]).clauses]
        tp += bench.match(pred, gold)
        n_pred += len(pred)
        n_gold += len(gold)
    assert len(bench.GOLD) == 50
    assert tp / n_pred >= 0.85 and tp / n_gold >= 0.85


def test_match_counts_heads_and_relations() -> None:
    bench = parser_r2r
    gold = [("robot", "past", ["table"]), ("door", "left_of", ["robot"])]
    assert bench.match([("robot", "past", ["round table"])], gold) == 1
    assert bench.match([("robot", "near", ["table"])], gold) == 0
    assert bench.match([("robot", "left_of", ["robot"])], gold) == 0
    assert bench.match(gold + gold, gold) == 2
