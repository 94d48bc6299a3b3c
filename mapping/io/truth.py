"""``truth.jsonl``: ground truth of a simulated or annotated tour (evaluation only; the mapper never reads it)."""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Annotated

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mapping.errors import InputError
from mapping.io.limits import bounded_lines

Finite = Annotated[float, Field(allow_inf_nan=False)]


class TruthRecord(BaseModel):
    """The true base pose at ``t`` (frame of the first line) and the ground-truth region it stands in."""

    model_config = ConfigDict(frozen=True, extra="allow")

    t: Finite
    x: Finite
    y: Finite
    theta: Finite
    region: str
    category: str


class Truth:
    """All truth records of a tour, with lookup of the record at a time."""

    def __init__(self, records: list[TruthRecord]) -> None:
        if not records:
            raise ValueError("truth has no records")
        self.records = sorted(records, key=lambda r: r.t)
        self.t = np.array([r.t for r in self.records])

    def __len__(self) -> int:
        return len(self.records)

    def at(self, t: float) -> TruthRecord:
        """The record whose time is nearest ``t``."""
        i = int(np.searchsorted(self.t, t))
        if i <= 0:
            return self.records[0]
        if i >= len(self.t):
            return self.records[-1]
        return self.records[i] if (self.t[i] - t) < (t - self.t[i - 1]) else self.records[i - 1]

    def poses(self) -> NDArray[np.float64]:
        """``(N, 3)`` true poses in record order."""
        return np.array([[r.x, r.y, r.theta] for r in self.records])


def read_truth(path: str | Path) -> Truth:
    """Read ``truth.jsonl`` (or a tour folder holding one); errors name ``file:line: field``."""
    p = Path(path)
    if p.is_dir():
        p = p / "truth.jsonl"
    records: list[TruthRecord] = []
    with p.open() as fh:
        for lineno, text in bounded_lines(fh, where=str(p)):
            if not text.strip():
                continue
            try:
                obj = json.loads(text)
            except json.JSONDecodeError as exc:
                raise InputError(p, lineno, "", f"not valid JSON ({exc.msg} at column {exc.colno})") from None
            try:
                records.append(TruthRecord.model_validate(obj))
            except ValidationError as exc:
                err = exc.errors(include_url=False)[0]
                field = ".".join(str(x) for x in err["loc"])
                raise InputError(p, lineno, field, "missing" if err["type"] == "missing" else err["msg"]) from None
    return Truth(records)


def write_truth(path: str | Path, records: Iterable[TruthRecord]) -> None:
    """Write one compact JSON object per line (deterministic bytes for a given input)."""
    with Path(path).open("w") as fh:
        for r in records:
            fh.write(json.dumps(r.model_dump(mode="json"), separators=(",", ":")) + "\n")
