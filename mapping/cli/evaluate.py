"""``semmap evaluate`` (map metrics, relations error, ATE/RPE) and ``semmap export-truth``."""

from __future__ import annotations

from pathlib import Path

import typer

from mapping.errors import SemmapError


def register(app: typer.Typer) -> None:
    app.command("evaluate")(evaluate)
    app.command("export-truth")(export_truth_command)


def evaluate(
    map_path: Path | None = typer.Argument(None, metavar="MAP.json", help="semantic map (semmap.semantic-map/1)"),
    tour: Path | None = typer.Argument(None, metavar="TOUR/", help="tour folder with truth.jsonl"),
    trajectory: Path | None = typer.Option(None, "--trajectory", help="TUM trajectory to score"),
    relations: Path | None = typer.Option(None, "--relations", help="Kümmerle et al. .relations file"),
    truth: Path | None = typer.Option(None, "--truth", help="tour folder (or truth.jsonl) for ATE/RPE"),
    config: Path | None = typer.Option(None, "--config", help="JSON/YAML config (its evaluation section)"),
    as_json: bool = typer.Option(False, "--json", help="print the results as JSON"),
) -> None:
    """Score a map against truth (§V of Hemachandra et al. 2014), or a trajectory against relations or truth."""
    from rich.console import Console

    from mapping.config import load_config
    from mapping.evaluation import report
    from mapping.evaluation.map_metrics import evaluate_map_files
    from mapping.evaluation.relations import read_relations, relations_error
    from mapping.evaluation.trajectory_error import trajectory_error
    from mapping.io.truth import read_truth
    from mapping.io.tum import read_tum, truth_trajectory

    cfg = load_config(config).evaluation
    console = Console()
    results: dict[str, object] = {}
    tables = []
    try:
        if map_path is not None:
            if tour is None:
                raise typer.BadParameter("give the tour folder after the map", param_hint="TOUR/")
            metrics = evaluate_map_files(map_path, tour, config=cfg)
            results["map"] = metrics.model_dump(mode="json")
            tables += report.map_metrics_tables(metrics)
        if (relations is not None or truth is not None) and trajectory is None:
            raise typer.BadParameter("--relations and --truth score a --trajectory", param_hint="--trajectory")
        if trajectory is not None:
            if relations is None and truth is None:
                raise typer.BadParameter(
                    "score the trajectory against --relations or --truth", param_hint="--trajectory"
                )
            traj = read_tum(trajectory)
            if relations is not None:
                rel = relations_error(
                    traj,
                    read_relations(relations),
                    exact_tolerance=cfg.timestamp_tolerance,
                    interpolation_gap=cfg.interpolation_gap,
                )
                results["relations"] = rel.model_dump(mode="json")
                tables.append(report.relations_table(rel))
            if truth is not None:
                err = trajectory_error(
                    traj,
                    truth_trajectory(read_truth(truth)),
                    delta=cfg.rpe_delta,
                    unit=cfg.rpe_unit,
                    exact_tolerance=cfg.timestamp_tolerance,
                    interpolation_gap=cfg.interpolation_gap,
                )
                results["trajectory"] = err.model_dump(mode="json")
                tables.append(report.trajectory_table(err))
        if not results:
            raise typer.BadParameter(
                "nothing to evaluate: give MAP.json TOUR/, or --trajectory with --relations/--truth"
            )
    except (SemmapError, OSError, ValueError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    if as_json:
        import json

        typer.echo(json.dumps(results, indent=2))
    else:
        for t in tables:
            console.print(t)


def export_truth_command(
    tour: Path = typer.Argument(..., metavar="TOUR/", help="tour folder with truth.jsonl"),
    out: Path = typer.Option(..., "--out", help="TUM file to write"),
) -> None:
    """Write a tour's true trajectory as TUM (``t x y z qx qy qz qw``) for evo."""
    from mapping.io.tum import export_truth

    try:
        export_truth(tour, out)
    except (SemmapError, OSError, ValueError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    typer.echo(f"wrote {out}")
