"""``semmap simulate``: write a simulated narrated guided tour (tour-log contract + truth)."""

from __future__ import annotations

from pathlib import Path

import typer


def register(app: typer.Typer) -> None:
    app.command("simulate")(simulate)


def simulate(
    floor: str = typer.Option("generated", "--floor", help="'generated', 'ipa:NAME' (a real ipa_room_segmentation map) or "
                                "'ipa:NAME+furniture' (its furniture plan for the laser)"),
    seed: int = typer.Option(0, "--seed", help="seeds the generated floor and the tour; same seed, same bytes"),
    out: Path = typer.Option(Path("tour"), "--out", help="tour folder to write"),
    rooms: int | None = typer.Option(None, "--rooms", min=1, help="rooms the tour visits (default: config tour_rooms)"),
    config: Path | None = typer.Option(None, "--config", help="JSON/YAML config file (its simulation section)"),
    data_dir: Path | None = typer.Option(None, "--data", help="shared data folder (default $SEMMAP_DATA or ../shared/data)"),
    images: bool | None = typer.Option(None, "--images/--no-images", help="render camera frames into images/ "
                                       "(default: config simulation.images)"),
) -> None:
    """Simulate a narrated guided tour of a floor plan (Hemachandra et al. 2014 §V setting)."""
    import time

    import numpy as np

    from mapping.config import load_config
    from mapping.errors import SemmapError
    from mapping.simulation.simulator import floor_from_spec, simulate_tour

    try:
        cfg = load_config(config).simulation
        if rooms is not None:
            cfg = cfg.model_copy(update={"tour_rooms": rooms})
        if images is not None:
            cfg = cfg.model_copy(update={"images": images})
        t0 = time.perf_counter()
        plan = floor_from_spec(floor, seed=seed, data_dir=data_dir)
        tour = simulate_tour(plan, config=cfg, rng=np.random.default_rng(seed))
        tour.write(out)
    except (SemmapError, OSError, ValueError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    n_utt = len(tour.narration)
    typer.echo(
        f"{out}: {plan.name}, {len(tour.plan.visits)} visits, {tour.length:.1f} m, {tour.duration:.1f} s, "
        f"{len(tour.truth)} scans, {len(tour.images)} images, {n_utt} utterances ({time.perf_counter() - t0:.1f} s)"
    )
