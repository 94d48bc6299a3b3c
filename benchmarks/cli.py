"""Argument parsing the benchmarks share."""

from __future__ import annotations


def int_ranges(text: str) -> list[int]:
    """``"0-2,5"`` -> ``[0, 1, 2, 5]``: the floor and seed lists of the benchmarks' command lines."""
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out
