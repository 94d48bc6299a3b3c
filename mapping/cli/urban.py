"""``semmap communities``, ``semmap simulate-route`` and ``semmap localise`` (urban semantic communities)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer


def _index_path(result: Path) -> Path:
    return result.with_suffix(".index.npz")


def register(app: typer.Typer) -> None:
    @app.command("communities")
    def communities(
        route: Path = typer.Argument(..., help="route folder with frames.jsonl (spec/urban-route.md)"),
        out: Path = typer.Option(..., "--out", help="result JSON; the localisation index goes beside it"),
        descriptor: str = typer.Option("case2", help="case1|case2|case3|case4 (§4.2)"),
        similarity: str = typer.Option("l2", help="l2|sad|jaccard (eq. 1, 4, 5)"),
        algorithm: str = typer.Option("leiden", help="leiden|louvain"),
        implementation: str = typer.Option("igraph", help="igraph|leidenalg"),
        resolution: Optional[float] = typer.Option(None, help="γ of eq. 2; omitted = sweep"),  # noqa: UP007
        graph: str = typer.Option("knn", help="dense (the paper's M) | knn (sparse)"),
        seed: int = typer.Option(0, help="first seed of the seed runs"),
        geojson: Optional[Path] = typer.Option(None, help="also write communities as GeoJSON (GNSS routes)"),  # noqa: UP007
    ) -> None:
        """Cut a drive into semantic communities; writes the result document."""
        from pydantic import ValidationError

        from mapping.config import UrbanConfig
        from mapping.errors import SemmapError
        from mapping.urban.pipeline import run_communities

        try:
            cfg = UrbanConfig(descriptor=descriptor, similarity=similarity, algorithm=algorithm,  # type: ignore[arg-type]
                              implementation=implementation, resolution=resolution, graph=graph, seed=seed)  # type: ignore[arg-type]  # fmt: skip
        except ValidationError as exc:
            err = exc.errors()[0]
            raise typer.BadParameter(f"{'.'.join(map(str, err['loc']))}: {err['msg']}") from None
        out.parent.mkdir(parents=True, exist_ok=True)
        try:
            result = run_communities(route, settings=cfg, index_out=_index_path(out))
        except SemmapError as exc:
            typer.echo(str(exc), err=True)
            raise typer.Exit(2) from None
        except ValueError as exc:  # a setting combination the library refuses (e.g. louvain + leidenalg)
            raise typer.BadParameter(str(exc)) from None
        result.write(out)
        if geojson is not None:
            from mapping.urban.result import write_geojson
            from mapping.urban.route import read_route

            write_geojson(result, read_route(route), geojson)
        ev = f", mean per-area accuracy {result.evaluation['mean_per_area']:.3f}" if result.evaluation else ""
        typer.echo(f"{len(result.communities)} frames, {result.n_communities} communities, "
                   f"Q={result.modularity:.3f} at γ={result.resolution}{ev} -> {out}")  # fmt: skip

    @app.command("simulate-route")
    def simulate_route_cmd(
        out: Path = typer.Option(..., "--out", help="route folder to write"),
        seed: int = typer.Option(0, "--seed"),
        frames: int = typer.Option(1500, help="at least this many frames"),
        areas: int = typer.Option(5, help="4-6 areas of distinct character (1-6 accepted)"),
        width: int = typer.Option(480),
        height: int = typer.Option(360),
        rgb: bool = typer.Option(False, help="also render RGB frames (left/) for the SIFT/ORB baselines"),
        stereo: bool = typer.Option(False, help="also render right/ images (stereo pairs for SGBM)"),
        gnss: bool = typer.Option(False, help="write GNSS (lat, lon, alt) instead of local poses"),
    ) -> None:
        """Render a synthetic drive that revisits areas (labels, 16-bit disparity, truth.jsonl)."""
        import numpy as np

        from mapping.urban.synthetic_route import simulate_route

        r = simulate_route(out, rng=np.random.default_rng(seed), n_frames=frames, n_areas=areas, width=width,
                           height=height, rgb=rgb, stereo=stereo, gnss=gnss)  # fmt: skip
        typer.echo(f"{r.n_frames} frames, {areas} areas, label mIoU {r.miou:.3f} -> {out}")

    @app.command("localise")
    def localise(
        result_dir: Path = typer.Argument(..., help="the result JSON of `semmap communities`, or its folder"),
        frames: list[Path] = typer.Argument(..., help="label PNGs of the frames to localise"),
        disparity: Optional[list[Path]] = typer.Option(None, help="disparity PNGs, one per frame"),  # noqa: UP007
        camera: Optional[str] = typer.Option(None, help='JSON: {"fx":..,"fy":..,"cx":..,"cy":..,"baseline":..}'),  # noqa: UP007
        k: int = typer.Option(10, help="nearest route frames that vote"),
    ) -> None:
        """Community and confidence of new frames, one JSON line each."""
        from mapping.urban.localisation import LocalisationIndex, LocalisationInputError, localise_images
        from mapping.urban.route import Camera

        path = result_dir
        if path.is_dir():
            found = sorted(path.glob("*.index.npz"))
            if not found:
                typer.echo(f"{path}: no *.index.npz (run `semmap communities --out` into it)", err=True)
                raise typer.Exit(2)
            index_file = found[0]
        else:
            index_file = _index_path(path)
        index = LocalisationIndex.load(index_file)
        cam = Camera.model_validate_json(camera) if camera else None
        if disparity and len(disparity) != len(frames):
            raise typer.BadParameter("give one --disparity per frame")
        try:
            locs = localise_images(index, list(frames), disparity=list(disparity) if disparity else None, camera=cam, k=k)
        except LocalisationInputError as exc:
            typer.echo(str(exc), err=True)
            raise typer.Exit(2) from None
        for f, loc in zip(frames, locs):
            typer.echo(json.dumps(loc.record(str(f))))
