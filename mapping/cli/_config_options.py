"""The config options ``semmap map`` and ``semmap map-batch`` share: ``--profile``, ``--config``, ``--set``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mapping.config import SemmapConfig
from mapping.config_profiles import DEFAULT_PROFILE, UnknownProfile, parse_set_items, profile_names, resolve_config

ProfileOption = Annotated[str, typer.Option(
    "--profile", help=f"named config profile ({', '.join(profile_names())}; docs/config.md, \"Profiles\"): 'robust' "
    "for real SLAM logs; --config and --set apply after it")]
ConfigFileOption = Annotated[Path | None, typer.Option("--config", help="JSON/YAML config override")]
SetOption = Annotated[list[str] | None, typer.Option(
    "--set", metavar="SECTION.FIELD=VALUE", help="one config field (VALUE as JSON, else a string), after the profile "
    "and --config; repeatable")]

__all__ = ["DEFAULT_PROFILE", "ConfigFileOption", "ProfileOption", "SetOption", "run_config"]


def run_config(profile: str, config_file: Path | None, sets: list[str] | None) -> SemmapConfig:
    """The defaults, then ``--profile``, then ``--config``, then ``--set``; a bad value is printed naming its option
    and the command exits with code 2 (a usage error)."""
    try:
        overrides = parse_set_items(sets or [])
    except ValueError as exc:
        typer.echo(f"--set {exc}", err=True)
        raise typer.Exit(code=2) from None
    try:
        config = resolve_config(profile, path=config_file)
    except UnknownProfile as exc:
        typer.echo(f"--profile: {exc}", err=True)
        raise typer.Exit(code=2) from None
    except ValueError as exc:  # pydantic's ValidationError is one
        typer.echo(f"--config {config_file}: {exc}", err=True)
        raise typer.Exit(code=2) from None
    try:
        return config.with_overrides(overrides)
    except ValueError as exc:
        typer.echo(f"--set: {exc}", err=True)
        raise typer.Exit(code=2) from None
