"""``semmap map-batch DIR... --workers N [--scheduler ADDRESS]``: many tours on Dask distributed."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from mapping.cli._config_options import DEFAULT_PROFILE, ConfigFileOption, ProfileOption, SetOption, run_config
from mapping.config import ParticleConfig


def register(app: typer.Typer) -> None:
    @app.command("map-batch")
    def map_batch_cmd(
        folders: Annotated[list[Path], typer.Argument(help="tour folders, or folders of tours/logs/archives")],
        out: Annotated[Path, typer.Option("--out", help="folder for one <name>.json map per input")] = Path("maps"),
        workers: Annotated[int, typer.Option("--workers", min=1, help="local worker processes")] = 2,
        scheduler: Annotated[
            str | None, typer.Option("--scheduler", help="existing Dask scheduler (tcp://host:8786); default: local")
        ] = None,
        particles: Annotated[int, typer.Option("--particles", min=1, help="particle count")] = 10,
        seed: Annotated[int, typer.Option("--seed", help="random seed")] = 0,
        profile: ProfileOption = DEFAULT_PROFILE,
        config_file: ConfigFileOption = None,
        sets: SetOption = None,
        pose_source: Annotated[str, typer.Option("--pose-source", help="CARMEN: 'odom' or 'flaser'")] = "odom",
        no_language: Annotated[bool, typer.Option("--no-language", help="ablation: do not ground utterances")] = False,
    ) -> None:
        """Map every tour with the same filter and outputs as ``semmap map``, one Dask task per tour."""
        from mapping.batch import engine_client, map_batch, tour_inputs

        base = run_config(profile, config_file, sets)
        cfg = base.model_copy(
            update={
                "particles": ParticleConfig(**{**base.particles.model_dump(), "count": particles, "seed": seed}),
                "language": base.language.model_copy(update={"enabled": base.language.enabled and not no_language}),
                "distributed": base.distributed.model_copy(
                    update={"workers": workers, "scheduler": scheduler or base.distributed.scheduler}
                ),
            }
        )
        try:
            inputs = tour_inputs(folders)
        except FileNotFoundError as exc:
            typer.echo(str(exc), err=True)
            raise typer.Exit(code=1) from None
        if not inputs:
            typer.echo("no tours found in " + ", ".join(map(str, folders)), err=True)
            raise typer.Exit(code=1)
        start = time.perf_counter()
        with engine_client(cfg.distributed) as client:
            n_workers = len(client.scheduler_info()["workers"])

            def done(res) -> None:  # type: ignore[no-untyped-def]
                if res.error:
                    typer.echo(f"FAILED {res.input}: {res.error}", err=True)
                else:
                    typer.echo(f"{res.input}: {res.nodes} nodes, {res.regions} regions in {res.seconds:.1f} s")

            try:
                results = map_batch(inputs, out, client=client, config=cfg, pose_source=pose_source, done=done)
            except ValueError as exc:
                typer.echo(str(exc), err=True)
                raise typer.Exit(code=1) from None
        failed = [r for r in results if r.error]
        dt = time.perf_counter() - start
        typer.echo(
            f"{len(results) - len(failed)}/{len(results)} tours mapped on {n_workers} workers in {dt:.1f} s -> {out}"
        )
        if failed:
            raise typer.Exit(code=1)
