"""``/api/sessions/{id}/...`` reads: the map, trajectory, grid, particles, regions, "where am I", "where is X", export.

Every mapper read is ``async``: it waits on the event loop for the mapper to catch up (bounded, then 503) and
runs the host call on the registry's read pool (:func:`server.routes.sessions.read_fresh`).
"""

from __future__ import annotations

import asyncio
import io
import json
from typing import Annotated, Any

from fastapi import APIRouter, File, HTTPException, Query, UploadFile
from fastapi.responses import PlainTextResponse, Response

from mapping.export import FORMATS, MapFormat
from mapping.semantic_map import input_digest
from server.deps import Authorized, LiveSessionDep, RegistryDep, SettingsDep, StoreDep
from server.live_session import LiveSession
from server.models import RegionSummary, SessionOut, WhereAnswer
from server.routes.sessions import create_or_refuse, read_fresh, session_out
from server.session_import import EXPORT_HEADER, import_session as stream_import
from server.store import EVENT, Store
from server.belief_views import vocabulary_view, where_sentence, where_view
from server.downloads import map_download, occupancy_download, trajectory_view
from server.settings import Settings
from server.views import all_regions, current_region, grid_image, map_document, particles_view, trajectory_text

router = APIRouter(prefix="/api/sessions", tags=["session maps"], dependencies=[Authorized])


def provenance_input(live: LiveSession, store: Store) -> str:
    """A session made of exactly one uploaded log digests that file, like ``semmap map FILE``; else its records."""
    jobs = [j for j in store.jobs(states=("done",)) if j.session == live.row.id and j.kind == "log"]
    if len(jobs) == 1 and not jobs[0].params.get("time_shift") and jobs[0].offset == live.next_seq and jobs[0].blob:
        try:
            return input_digest([store.blob_path(jobs[0].blob)])
        except KeyError:
            pass
    return live.digest()


def _no_nodes(live: LiveSession) -> HTTPException:
    return HTTPException(409, f"session_id: session {live.row.id!r} has no nodes yet (post scans with odometry)")


_MAP_CONTENT = {media.split(";")[0]: {} for media, _ in FORMATS.values()}
GridResolution = Annotated[float, Query(gt=0.01, le=1.0, description="occupancy cell size in metres")]


@router.get("/{session_id}/map", responses={200: {"content": _MAP_CONTENT},
                                           503: {"description": "the mapper is still behind after the read's wait"}})
async def get_map(
    live: LiveSessionDep, store: StoreDep, settings: SettingsDep,
    format: Annotated[MapFormat, Query(description="semantic-map (default) or a download format (docs/rest-api.md)")] = "semantic-map",
    resolution: GridResolution = 0.05,
) -> Response:  # fmt: skip
    """The semantic-map document of the ML particle (``semantic-map.md``), or the map in another ``format``:
    ``geojson``, ``tum`` (the trajectory), ``occupancy`` (a .tar.gz of PGM + YAML), ``spark-dsg`` (JSON)."""
    # The digest is taken in the read's thread, right before the map is made (after the wait).
    doc = await read_fresh(live, settings, map_document, lambda: provenance_input(live, store), encode=True, share="map")
    if doc == b"null":
        raise _no_nodes(live)
    if format == "semantic-map":
        return Response(doc, media_type="application/json")
    media, suffix = FORMATS[format]
    if format == "occupancy":
        body = await asyncio.to_thread(occupancy_download, await read_fresh(live, settings, grid_image, resolution), resolution)
    else:
        traj = await read_fresh(live, settings, trajectory_view) if format in ("geojson", "tum") else None
        body = await asyncio.to_thread(map_download, format, doc, traj)
    disposition = f'attachment; filename="session-{live.row.id}-map{suffix}"'
    return Response(body, media_type=media, headers={"Content-Disposition": disposition})


@router.get("/{session_id}/trajectory", response_class=PlainTextResponse)
async def get_trajectory(live: LiveSessionDep, settings: SettingsDep) -> str:
    """TUM text, one corrected pose per scan."""
    return await read_fresh(live, settings, trajectory_text)  # type: ignore[no-any-return]


def _png(grid: tuple[Any, Any]) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(grid[0]).save(buf, format="PNG")
    return buf.getvalue()


@router.get("/{session_id}/grid.png", response_class=Response, responses={200: {"content": {"image/png": {}}}})
async def get_grid(live: LiveSessionDep, settings: SettingsDep, resolution: GridResolution = 0.05) -> Response:
    """Occupancy grid PNG (0 occupied, 254 free, 205 unknown); origin and resolution in headers."""
    grid = await read_fresh(live, settings, grid_image, resolution)
    if grid is None:
        raise _no_nodes(live)
    origin = grid[1]
    headers = {"X-Grid-Origin": f"{origin[0]:.6f},{origin[1]:.6f}", "X-Grid-Resolution": repr(resolution)}
    return Response(await asyncio.to_thread(_png, grid), media_type="image/png", headers=headers)


@router.get("/{session_id}/particles", responses={200: {"content": {"application/json": {"schema": {"type": "object"}}}}})
async def get_particles(live: LiveSessionDep, settings: SettingsDep) -> Response:
    """Weights, ESS history and each particle's region-graph summary."""
    return Response(await read_fresh(live, settings, particles_view, encode=True), media_type="application/json")


@router.get("/{session_id}/regions", response_model=list[RegionSummary])
async def get_regions(live: LiveSessionDep, settings: SettingsDep) -> list[RegionSummary]:
    """Every region of the ML particle with its category and label distributions."""
    return await read_fresh(live, settings, all_regions)  # type: ignore[no-any-return]


@router.get("/{session_id}/region", response_model=RegionSummary)
async def get_current_region(live: LiveSessionDep, settings: SettingsDep) -> RegionSummary:
    """Which region am I in: the newest node's region with its category and label distributions."""
    region = await read_fresh(live, settings, current_region)
    if region is None:
        raise HTTPException(409, f"session_id: session {live.row.id!r} has no nodes yet")
    return region  # type: ignore[no-any-return]


async def where_answer(live: LiveSession, settings: Settings, label: str) -> WhereAnswer | None:
    """Where is ``label`` over all particles (:func:`server.belief_views.where_view`), None when no particle knows
    the label; 409 before the first node."""
    found = await read_fresh(live, settings, where_view, label)
    if found is not None and not found:
        raise _no_nodes(live)
    return None if found is None else WhereAnswer(**found, answer=where_sentence(found, live.row.particles))


@router.get("/{session_id}/where", response_model=WhereAnswer)
async def get_where(
    live: LiveSessionDep, settings: SettingsDep, label: Annotated[str, Query(min_length=1, max_length=100)]
) -> WhereAnswer:
    """Where is X over all particles: places ranked by probability mass, whether any utterance named X (else the
    answer says there is no evidence), and the ML particle's regions ranked by p(label = X)."""
    where = await where_answer(live, settings, label)
    if where is None:
        known = await read_fresh(live, settings, vocabulary_view)
        raise HTTPException(422, f"label: {label!r} is not in the vocabulary ({', '.join(known)})")
    return where


@router.get("/{session_id}/export", response_class=PlainTextResponse)
def export_session(live: LiveSessionDep, store: StoreDep) -> PlainTextResponse:
    """The session as one JSON-lines file: a header, then its records (a tour log; readers skip the extras)."""
    row = live.row
    header = {"type": EXPORT_HEADER, "version": 1, "name": row.name, "particles": row.particles,
              "seed": row.seed, "language": row.language, "profile": row.profile,
              "odometry_delay_s": row.odometry_delay_s}  # fmt: skip
    lines = [json.dumps(header)]
    for _seq, kind, body in store.iter_records(row.id):
        lines.append(body if kind == EVENT else json.dumps({"type": "semmap.finish"}))
    return PlainTextResponse(
        "\n".join(lines) + "\n", media_type="application/x-ndjson",
        headers={"Content-Disposition": f'attachment; filename="session-{row.id}.jsonl"'},
    )  # fmt: skip


@router.post("/import", status_code=201, response_model=SessionOut)
def import_session(registry: RegistryDep, store: StoreDep, file: Annotated[UploadFile, File()]) -> SessionOut:
    """A file from ``/export`` becomes a new session with the same records (so the same map); validated while it
    streams, the first bad line named (``server/session_import.py``). Stored only: the new session maps them when
    it is first used (a replay, as after a restart)."""
    session_id = stream_import(file.file, file.filename or "upload", store, create=lambda body: create_or_refuse(registry, body))
    return session_out(registry, session_id)
