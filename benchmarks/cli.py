"""Argument parsing the benchmarks share."""

from __future__ import annotations

import argparse


def int_ranges(text: str) -> list[int]:
    """``"0-2,5"`` -> ``[0, 1, 2, 5]``: the floor and seed lists of the benchmarks' command lines."""
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def profile_option(ap: argparse.ArgumentParser, *, help: str = "") -> None:
    """``--profile NAME``: the named profile (:mod:`mapping.config_profiles`) the ``--set`` options apply after; a
    name that is not a profile is refused with the valid ones listed."""
    from mapping.config_profiles import DEFAULT_PROFILE, get_profile, profile_names

    def known(name: str) -> str:
        try:
            return get_profile(name).name
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    ap.add_argument("--profile", type=known, default=DEFAULT_PROFILE, metavar="|".join(profile_names()),
                    help=help or f"config profile the --set options apply after (default: {DEFAULT_PROFILE}, the "
                    "defaults; docs/config.md, \"Profiles\")")


def config_overrides(items: list[str], *, profile: str = "paper") -> dict[str, object]:
    """Profile ``profile``'s overrides (:mod:`mapping.config_profiles`; ``paper``: none), then ``--set
    SECTION.FIELD=VALUE`` options (VALUE as JSON, else a string), as keys of
    :meth:`mapping.config.SemmapConfig.with_overrides`, checked now rather than in the workers. Keys of the layout
    before the config followed Algorithm 1 (``topology.closure_pcm_chi2``) are accepted (docs/config.md)."""
    from mapping.config import SemmapConfig
    from mapping.config_profiles import parse_set_items, profile_overrides

    try:
        parsed = parse_set_items(items)
    except ValueError as e:
        raise SystemExit(f"--set {e}") from None
    out = profile_overrides(profile, parsed)
    try:
        SemmapConfig().with_overrides(out)
    except ValueError as e:  # pydantic's ValidationError is one
        raise SystemExit(f"--set: {e}") from None
    return out


def overrides_needing_out(items: list[str], *, out_given: bool, profile: str = "paper") -> dict[str, object]:
    """:func:`config_overrides` of a benchmark whose default results file holds the default configuration's figures:
    ``--set`` or a profile other than ``paper`` without ``--out`` is refused, so an override never overwrites them."""
    overrides = config_overrides(items, profile=profile)
    if overrides and not out_given:
        what = "--set" if items else "--profile"
        raise SystemExit(f"{what}: give --out too (the default results are those of the default configuration)")
    return overrides
