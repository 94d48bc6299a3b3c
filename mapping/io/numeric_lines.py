"""Whitespace-separated numeric text files (TUM trajectories, Kümmerle relation files), read one way."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

from mapping.errors import InputError
from mapping.io.limits import bounded_lines


def numeric_rows(path: Path, fields: tuple[str, ...], *, commas: bool = False) -> Iterator[tuple[int, list[float]]]:
    """``(line number, values)`` of each data line; ``#`` lines and blanks skipped.

    Every line must hold exactly ``len(fields)`` finite numbers; errors name file, line and field.
    ``commas`` also accepts commas as separators.
    """
    spec = " ".join(fields)
    with path.open() as fh:
        for lineno, text in bounded_lines(fh, where=str(path)):
            s = text.strip()
            if not s or s.startswith("#"):
                continue
            parts = (s.replace(",", " ") if commas else s).split()
            if len(parts) != len(fields):
                field = fields[len(parts)] if len(parts) < len(fields) else ""
                raise InputError(path, lineno, field, f"expected {len(fields)} numbers '{spec}', got {len(parts)}")
            vals: list[float] = []
            for name, tok in zip(fields, parts, strict=True):
                try:
                    v = float(tok)
                except ValueError:
                    raise InputError(path, lineno, name, f"not a number: {tok!r}") from None
                if not math.isfinite(v):
                    raise InputError(path, lineno, name, f"not finite: {tok!r}")
                vals.append(v)
            yield lineno, vals
