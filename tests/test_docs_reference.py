"""docs/ is reference (what the code does and why, in the present tense); measured results and their history
live in benchmarks/results/ (notes/ for the lab notes). No page carries a commit id, a session number, a date or
a lab-notebook phrase."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"

#: What marks a lab-notebook line. A commit id is 7-40 hex digits with at least one digit and one letter, not
#: part of a longer word or path ("d76072f4", "111af7b"; not "1000000", not "accede").
LAB_NOTEBOOK = {
    "commit id": re.compile(r"(?<![\w-])(?=[0-9a-f]*[0-9])(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}(?![\w-])"),
    "session number": re.compile(r"\b[Ss]ession \d+\b"),
    "date": re.compile(r"\b(?:19|20)\d\d-[01]\d-[0-3]\d\b"),
    "dated measurement": re.compile(r"\bMeasured\b|\btoday\b|\byesterday\b|\bthis round\b|\bat commit\b|\bgit archive\b"),
}


def lab_notebook_lines(text: str) -> list[str]:
    """``line N: <what>: '<match>'`` for every lab-notebook mark in ``text``."""
    found = []
    for n, line in enumerate(text.splitlines(), 1):
        for what, pattern in LAB_NOTEBOOK.items():
            found += [f"line {n}: {what}: {m.group(0)!r}" for m in pattern.finditer(line)]
    return found


def test_the_patterns_catch_what_they_are_for() -> None:
    text = ("mean gain +17.9 (commit 382e7bf)\n**Session 7: intervals**\nMeasured at 111af7b\nrun on 2026-12-23\n"
            "1000000 nodes, accede, sha256 digests, benchmarks/results/urban_camvid.md, session 5's door geometry\n")
    found = lab_notebook_lines(text)
    assert found == ["line 1: commit id: '382e7bf'", "line 2: session number: 'Session 7'",
                     "line 3: commit id: '111af7b'", "line 3: dated measurement: 'Measured'",
                     "line 4: date: '2026-12-23'", "line 5: session number: 'session 5'"]


@pytest.mark.parametrize("page", sorted(DOCS.rglob("*.md")), ids=lambda p: str(p.relative_to(DOCS)))
def test_docs_page_is_reference_not_lab_notebook(page: Path) -> None:
    found = lab_notebook_lines(page.read_text())
    assert not found, (f"docs/{page.relative_to(DOCS)} reads as a lab notebook (move the measurement to "
                       f"benchmarks/results/notes/ and leave a pointer): " + "; ".join(found))
