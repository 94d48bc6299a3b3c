"""Argument parsing the benchmarks share."""

from __future__ import annotations

import json


def int_ranges(text: str) -> list[int]:
    """``"0-2,5"`` -> ``[0, 1, 2, 5]``: the floor and seed lists of the benchmarks' command lines."""
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def config_overrides(items: list[str]) -> dict[str, object]:
    """``--set SECTION.FIELD=VALUE`` options (VALUE as JSON, else a string) as keys of
    :meth:`mapping.config.SemmapConfig.with_overrides`, checked now rather than in the workers. Keys of the layout
    before the config followed Algorithm 1 (``topology.closure_pcm_chi2``) are accepted (docs/config.md)."""
    from mapping.config import SemmapConfig

    out: dict[str, object] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--set {item}: expected SECTION.FIELD=VALUE")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    try:
        SemmapConfig().with_overrides(out)
    except ValueError as e:  # pydantic's ValidationError is one
        raise SystemExit(f"--set: {e}") from None
    return out


def overrides_needing_out(items: list[str], *, out_given: bool) -> dict[str, object]:
    """:func:`config_overrides` of a benchmark whose default results file holds the default configuration's figures:
    ``--set`` without ``--out`` is refused, so an override never overwrites them."""
    overrides = config_overrides(items)
    if overrides and not out_given:
        raise SystemExit("--set: give --out too (the default results are those of the default configuration)")
    return overrides
