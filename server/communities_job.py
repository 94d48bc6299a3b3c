"""The ``communities`` job: semantic communities of an urban route, uploaded or on the server (``mapping.urban``)."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path
from typing import Any

from mapping.errors import InputError, SemmapError
from mapping.io.archive import extract_archive
from server.jobs import Cancelled, JobContext
from server.mapper_host import forkserver_context
from server.route_source import ROUTE_FILE, check_images_inside, resolve_route_path
from server.store import Store


def job_files(store: Store, job_id: str) -> Path:
    """The folder of a community job's files (localisation index, layout, pictures) in the data folder."""
    if not job_id.isalnum():
        raise KeyError(job_id)
    return store.jobs_dir / job_id


def route_folder(archive: Path, dest: Path, *, label: str) -> Path:
    """Safely extract ``archive`` (members escaping it are rejected) and find the route folder in it."""
    try:
        extract_archive(archive, dest)
    except InputError as exc:
        # The safe extraction has run; it only failed to find a *tour* folder, which a route is not.
        if not exc.reason.startswith("holds no"):
            raise SemmapError(str(exc).replace(str(archive), label)) from None
    found = sorted(dest.rglob(ROUTE_FILE), key=lambda p: (len(p.parts), str(p)))
    if not found:
        raise SemmapError(f"{label}: holds no {ROUTE_FILE} (not an urban route folder)")
    return found[0].parent


def dense_refusal(frames: int, cap: int) -> str:
    """Why a ``graph=dense`` job of ``frames`` frames is refused (its graph grows with frames squared)."""
    return (f"graph: dense would build a {frames} x {frames} graph ({frames} frames, more than dense_max_frames = "
            f"{cap}); use graph=knn")  # fmt: skip


def make_communities_job(store: Store, *, data_root: Path | None = None, dense_max_frames: int = 1000):  # type: ignore[no-untyped-def]
    """The job body; ``data_root`` is where a job's ``path`` (a server-side route) is resolved; a ``graph=dense``
    route of more than ``dense_max_frames`` frames fails before its graph is built."""
    # The feature pool's workers come from multiprocessing's one forkserver: settle its preloads (the guard
    # that ends it and them with the server, docs/reliability.md) before a resumed job can start it.
    forkserver_context()

    def run(ctx: JobContext) -> dict[str, Any]:
        from mapping.config import UrbanConfig
        from mapping.urban.communities import Cancelled as UrbanCancelled
        from mapping.urban.pipeline import run_communities
        from mapping.urban.result_files import INDEX, write_result_files
        from mapping.urban.result_summary import write_summary_files
        from mapping.urban.route import read_route

        params = ctx.row.params
        given = params.get("path")
        label = str(given if given is not None else params.get("filename", "route"))
        settings = UrbanConfig(**params.get("settings", {}))
        out = job_files(store, ctx.id)
        # A resumed job starts over: files of an interrupted run are replaced.
        shutil.rmtree(out, ignore_errors=True)
        out.mkdir(parents=True)
        # In the data folder's tmp/, which the next start sweeps if the server is killed mid-extraction.
        with tempfile.TemporaryDirectory(prefix="route-", dir=store.tmp_dir) as tmp:
            # Where the route's images may be: the extracted archive, and for a path job the data root.
            allowed, outside = [Path(tmp).resolve()], "the uploaded archive"
            if given is None:
                folder = route_folder(store.blob_path(ctx.row.blob or ""), Path(tmp), label=label)
            else:
                # Checked again here: a resumed job must not follow a link swapped in since it was posted.
                source = resolve_route_path(data_root, str(given))
                folder = source if source.is_dir() else route_folder(source, Path(tmp), label=label)
                assert data_root is not None  # resolve_route_path refuses paths without a root
                allowed, outside = [*allowed, data_root.resolve()], "the server's data root"
            try:
                route = read_route(folder)
                if settings.graph == "dense" and len(route.frames) > dense_max_frames:
                    raise SemmapError(dense_refusal(len(route.frames), dense_max_frames))
                check_images_inside(route, allowed, outside=outside)
                result = run_communities(
                    folder, settings=settings, progress=lambda f, _msg: ctx.progress(min(f, 0.98)),
                    should_cancel=lambda: ctx.jobs.cancel_requested(ctx.id), index_out=out / INDEX,
                )  # fmt: skip
            except UrbanCancelled:
                raise Cancelled() from None
            except SemmapError as exc:  # InputError, or InputErrors when several records are bad
                raise SemmapError(str(exc).replace(str(folder), label)) from None
            # The thumbnails read the route's label images, so this runs before the folder goes.
            done_route = read_route(folder)
            names = write_result_files(out, done_route, result.confidence or {})
            names += write_summary_files(out, done_route, result)
        doc = json.loads(result.model_dump_json(exclude_none=True))
        doc["files"] = {n: f"/api/jobs/{ctx.id}/files/{n}" for n in names}
        return doc

    return run
