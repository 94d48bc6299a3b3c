"""Write a tour folder in the tour-log contract (``shared/spec/tour-log.md``).

Output bytes depend only on the events: compact JSON, fixed key order, floats written by
``repr`` (shortest round-trip form), so a seeded simulator gives byte-identical tours.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

from mapping.events import AnyEvent
from mapping.io.truth import TruthRecord, write_truth


def write_tour(
    folder: str | Path,
    events: Iterable[AnyEvent],
    *,
    truth: Iterable[TruthRecord] | None = None,
) -> Path:
    """Write ``tour.jsonl`` (and ``truth.jsonl`` when given) into ``folder``; returns the folder.

    Images named by ``image`` events must already be in ``folder/images``.
    """
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "tour.jsonl").open("w") as fh:
        for ev in events:
            fh.write(json.dumps(ev.to_record(), separators=(",", ":")) + "\n")
    if truth is not None:
        write_truth(out / "truth.jsonl", truth)
    return out
