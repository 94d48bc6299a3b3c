"""``semmap validate PATH``: check a tour, tour archive, CARMEN log or ROS bag; exit 1 on bad input."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mapping.io.validation import format_report, validate


def register(app: typer.Typer) -> None:
    @app.command("validate")
    def validate_cmd(
        path: Annotated[Path, typer.Argument(help="tour folder/archive, CARMEN .clf/.log[.gz], .bag, .mcap or ROS2 bag folder")],
        pose_source: Annotated[
            str, typer.Option("--pose-source", help="CARMEN odometry: 'odom' (ODOM lines) or 'flaser' (FLASER poses)")
        ] = "odom",
        as_json: Annotated[bool, typer.Option("--json", help="print the report as JSON")] = False,
    ) -> None:
        """Print counts per event type, beam counts, duration and odometry path length; list every bad record on stderr."""
        if pose_source not in ("odom", "flaser"):
            raise typer.BadParameter("must be 'odom' or 'flaser'", param_hint="--pose-source")
        report = validate(path, pose_source=pose_source)  # type: ignore[arg-type]
        typer.echo(report.model_dump_json(indent=2) if as_json else format_report(report))
        for line in report.errors:
            typer.echo(line, err=True)
        if not report.ok:
            raise typer.Exit(code=1)
