"""``semmap parse "TEXT" [--json]``: show how the narration parser reads one utterance (issue 5)."""

from __future__ import annotations

import json
from typing import Annotated

import typer

from mapping.language import parse_utterance


def register(app: typer.Typer) -> None:
    @app.command("parse")
    def parse_cmd(
        text: Annotated[str, typer.Argument(help="one typed utterance, e.g. \"the kitchen is down the hall\"")],
        as_json: Annotated[bool, typer.Option("--json", help="print the parse as one JSON document")] = False,
    ) -> None:
        """Parse a narration utterance into an egocentric label, spatial clauses, or a typed rejection."""
        result = parse_utterance(text)
        if as_json:
            typer.echo(json.dumps(result.model_dump()))
            return
        if result.kind == "rejected":
            typer.echo(f"rejected ({result.reason}): {result.detail}")
        else:
            typer.echo(result.kind)
        for c in result.clauses:
            figs = " + ".join(c.figures)
            if c.relation is None:
                typer.echo(f"  label   {figs}  (the current region)")
            else:
                typer.echo(f"  clause  {figs}  {c.relation}  {' and '.join(c.landmarks)}")
