"""``semmap map PATH``: build the semantic graph of a tour, log or bag and write its outputs."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from mapping.cli._config_options import DEFAULT_PROFILE, ConfigFileOption, ProfileOption, SetOption, run_config
from mapping.errors import InputError, SemmapError
from mapping.map_export import occupancy_grid, semantic_map, trajectory, write_grid
from mapping.io.tum import write_tum
from mapping.pipeline import map_path
from mapping.semantic_map import write_map
from mapping.uncertainty import ParticleBelief


def where_text(belief: ParticleBelief, label: str) -> str:
    """``--where``: the three places of most mass for ``label`` over all particles, and whether any utterance named it."""
    if not belief.known(label):
        return f"{label!r}: not a label of this map"
    found = belief.where(label)
    head = f"{label!r}: heard in {found.heard} utterance(s)" if found.evidence else f"{label!r}: no evidence (no utterance named it)"
    rows = [f"  p = {pl['p']:.3f}  region {pl['region'] if pl['region'] is not None else '-'}  nodes "
            f"{pl['nodes'][0]}..{pl['nodes'][-1]}  centre ({pl['centre'][0]:.1f}, {pl['centre'][1]:.1f})"
            for pl in found.places[:3]]  # fmt: skip
    return "\n".join([head, *rows])


def register(app: typer.Typer) -> None:
    @app.command("map")
    def map_cmd(
        path: Annotated[Path, typer.Argument(help="tour folder/archive, CARMEN log, ROS bag or MCAP")],
        out: Annotated[Path, typer.Option("--out", help="semantic-map JSON to write")] = Path("map.json"),
        particles: Annotated[int, typer.Option("--particles", min=1, help="particle count")] = 10,
        seed: Annotated[int, typer.Option("--seed", help="random seed")] = 0,
        traj: Annotated[Path | None, typer.Option("--trajectory", help="TUM trajectory, one pose per scan")] = None,
        grid: Annotated[Path | None, typer.Option("--grid", help="occupancy grid PREFIX (.pgm + .yaml)")] = None,
        g2o: Annotated[Path | None, typer.Option("--g2o", help="the ML particle's pose graph")] = None,
        baseline: Annotated[str, typer.Option("--baseline", help="'none' or 'fixed' (the old framework)")] = "none",
        profile: ProfileOption = DEFAULT_PROFILE,
        config_file: ConfigFileOption = None,
        sets: SetOption = None,
        pose_source: Annotated[str, typer.Option("--pose-source", help="CARMEN: 'odom' or 'flaser'")] = "odom",
        no_language: Annotated[bool, typer.Option("--no-language", help="ablation: do not ground utterances")] = False,
        camera_model: Annotated[str | None, typer.Option("--camera-model", help="camera scene classifier JSON "
                                "(`semmap train-camera`), 'builtin' = the shipped one, 'none' = off "
                                "(default: config semantics.camera_classifier)")] = None,
        camera_topic: Annotated[str | None, typer.Option("--camera-topic", help="bags: the Image or CompressedImage "
                                "topic to read (default: the first camera topic)")] = None,
        hypotheses: Annotated[int | None, typer.Option(
            "--hypotheses", min=1, help="also write the K most probable distinct maps to OUT's stem + .hypotheses.json",
        )] = None,
        where: Annotated[str | None, typer.Option("--where", help="print where LABEL is, over all particles")] = None,
    ) -> None:
        """Run the Rao-Blackwellized semantic-graph filter and write the ML particle's map."""
        if baseline not in ("none", "fixed"):
            raise typer.BadParameter("must be 'none' or 'fixed'", param_hint="--baseline")
        base = run_config(profile, config_file, sets)
        cfg = base.for_run(particles=particles, seed=seed, language=not no_language, baseline=baseline,
                           camera_model=camera_model)
        start = time.perf_counter()
        with Progress(
            TextColumn("[bold]mapping"), BarColumn(bar_width=None), TextColumn("{task.fields[info]}"),
            TimeElapsedColumn(), transient=True,
        ) as bar:
            task = bar.add_task("map", total=None, info="")

            def progress(mapper) -> None:  # type: ignore[no-untyped-def]
                n = len(mapper.nodes)
                rate = n / max(time.perf_counter() - start, 1e-9)
                regions = len(mapper.ml_particle().topology.members)
                ess = mapper.ess_history[-1] if mapper.ess_history else float(len(mapper.particles))
                bar.update(task, info=f"{n} nodes, {rate:.1f} nodes/s, {regions} regions, "
                                      f"ESS {ess:.1f}/{len(mapper.particles)}")  # fmt: skip

            bad_frames: list[InputError] = []
            try:
                mapper, digest = map_path(path, config=cfg, pose_source=pose_source, progress=progress,  # type: ignore[arg-type]
                                          topics={"camera": camera_topic} if camera_topic else None,
                                          bad_frames=bad_frames)
            except SemmapError as exc:
                typer.echo(str(exc), err=True)
                raise typer.Exit(code=1) from None
        for err in bad_frames:
            typer.echo(f"skipped frame: {err}", err=True)
        if not mapper.nodes:
            typer.echo(f"{path}: no scans with odometry to map", err=True)
            raise typer.Exit(code=1)
        doc = semantic_map(mapper, input_digest=digest)
        write_map(out, doc)
        written = {"semantic map": out}
        if traj is not None:
            written["trajectory (TUM)"] = write_tum(traj, trajectory(mapper))
        if grid is not None:
            image, origin = occupancy_grid(mapper)
            yaml = write_grid(grid, image, origin)
            written["occupancy grid"] = yaml.with_suffix(".pgm")
            written["grid YAML (nav2 map_server)"] = yaml
        if g2o is not None:
            mapper.ml_particle().poses.to_g2o(g2o)
            written["pose graph (g2o)"] = g2o
        if hypotheses is not None:
            doc_k = mapper.belief().hypotheses_document(hypotheses, input_digest=digest)
            path_k = out.with_name(out.stem + ".hypotheses.json")
            path_k.write_text(json.dumps(doc_k, indent=2) + "\n")
            shown = ", ".join(f"{h['probability']:.3f}" for h in doc_k["hypotheses"])
            typer.echo(f"{len(doc_k['hypotheses'])} of {doc_k['distinct']} distinct maps (p = {shown}) -> {path_k}")
        if where is not None:
            typer.echo(where_text(mapper.belief(), where))
        dt = time.perf_counter() - start
        ess = mapper.ess_history[-1] if mapper.ess_history else float(particles)
        typer.echo(
            f"{len(doc.nodes)} nodes, {len(doc.regions)} regions, {len(doc.region_edges)} region edges "
            f"in {dt:.1f} s ({1000 * dt / len(doc.nodes):.1f} ms/node, {particles} particles, final ESS {ess:.1f}) -> {out}"
        )
        for what, path in written.items():
            typer.echo(f"  {what}: {Path(path).resolve()}")
