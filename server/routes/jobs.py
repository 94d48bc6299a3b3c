"""``/api/jobs``: background job state, its server-sent progress events, results, cancel."""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator
from typing import Annotated, Any, Literal

from pathlib import Path

import numpy as np
from fastapi import APIRouter, Depends, File, Form, HTTPException, Query, Request, UploadFile, WebSocket
from fastapi.responses import FileResponse, HTMLResponse, StreamingResponse
from pydantic import BaseModel, Field, ValidationError

from server.deps import Authorized, JobsDep, RegistryDep, SettingsDep, SignerDep, StoreDep, is_authorized
from server.jobs import TERMINAL
from server.models import JobCreated, JobOut
from server.store import JobRow, Store

router = APIRouter(prefix="/api/jobs", tags=["jobs"])


def _job(store: Store, job_id: str) -> JobRow:
    row = store.job(job_id)
    if row is None:
        raise HTTPException(404, f"job_id: no job {job_id!r}")
    return row


def job_out(row: JobRow, signer: Any) -> JobOut:
    ticket, _ = signer.issue(f"job:{row.id}")
    return JobOut(
        id=row.id, kind=row.kind, session=row.session, state=row.state,  # type: ignore[arg-type]
        progress=row.progress, error=row.error, events_url=f"/api/jobs/{row.id}/events?ticket={ticket}",
        created=row.created, filename=row.params.get("filename"), path=row.params.get("path"),
        settings=row.params.get("settings"), stage=row.params.get("stage"),
        skipped_frames=row.result.get("skipped_frames") if isinstance(row.result, dict) else None,
    )  # fmt: skip


@router.post("/communities", status_code=202, response_model=JobCreated, dependencies=[Authorized])
def post_communities(
    store: StoreDep, jobs: JobsDep, settings: SettingsDep, signer: SignerDep,
    file: Annotated[UploadFile | None, File(description="a route folder as .zip/.tar.gz (or give path)")] = None,
    path: Annotated[str | None, Form(description="extension: a route folder or archive on the server, relative to "
                                     "its data root ($SEMMAP_DATA), read in place (or give file)")] = None,
    descriptor: Annotated[Literal["case1", "case2", "case3", "case4"] | None, Form()] = None,
    similarity: Annotated[Literal["l2", "sad", "jaccard"] | None, Form()] = None,
    algorithm: Annotated[Literal["leiden", "louvain"] | None, Form()] = None,
    resolution: Annotated[float | None, Form(gt=0.0)] = None,
    graph: Annotated[Literal["dense", "knn"] | None, Form()] = None,
    seed: Annotated[int | None, Form(ge=0)] = None,
) -> JobCreated:  # fmt: skip
    """Semantic communities of an urban route (``urban-route.md``) as a background job."""
    from mapping.config import UrbanConfig
    from server.route_source import RoutePathError, normalised, resolve_route_path

    # 1. The route's source: exactly one of an upload and a server-side path (a blank path is none).
    given = normalised(path) if path is not None and path.strip() else None
    if file is not None and given is not None:
        raise HTTPException(422, "path: give either file (an uploaded route archive) or path, not both")
    if file is None and given is None:
        raise HTTPException(422, "file: missing: upload a route archive as file, or name a server-side route in path")
    suffix = None
    if file is not None:
        filename = file.filename or ""
        suffix = next((s for s in (".tar.gz", ".tgz", ".tar", ".zip") if filename.lower().endswith(s)), None)
        if suffix is None:
            raise HTTPException(422, f"file: {filename!r} is not a .zip/.tar.gz route folder")
    else:
        try:
            resolve_route_path(settings.data_root, str(given))
        except RoutePathError as exc:
            raise HTTPException(422, str(exc)) from None
    # 2. The settings, validated as the library's config.
    given_settings = {"descriptor": descriptor, "similarity": similarity, "algorithm": algorithm,
                      "resolution": resolution, "graph": graph, "seed": seed}  # fmt: skip
    chosen = {k: v for k, v in given_settings.items() if v is not None}
    try:
        UrbanConfig(**chosen)
    except ValueError as exc:
        raise HTTPException(422, f"settings: {exc}") from None
    # 3. The job: an upload is stored as a blob; a path is stored as given and read in place by the job.
    if file is not None:
        assert suffix is not None
        try:
            name, size = store.put_blob(file.file, suffix=suffix, limit=settings.max_upload_bytes)
        except ValueError as exc:
            raise HTTPException(413, f"file: {exc}") from None
        params: dict[str, Any] = {"filename": filename, "settings": chosen}
    else:
        name, params = None, {"path": given, "settings": chosen}
    job = jobs.create("communities", session=None, blob=name, params=params)
    ticket, _ = signer.issue(f"job:{job}")
    return JobCreated(job=job, events_url=f"/api/jobs/{job}/events?ticket={ticket}")


@router.get("", response_model=list[JobOut], dependencies=[Authorized])
def list_jobs(
    store: StoreDep, signer: SignerDep,
    kind: Annotated[Literal["log", "communities"] | None, Query(description="only jobs of this kind")] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
) -> list[JobOut]:  # fmt: skip
    """Jobs, newest first (extension: the web page's jobs panel lists them)."""
    rows = [r for r in store.jobs() if kind is None or r.kind == kind]
    return [job_out(r, signer) for r in reversed(rows[-limit:])]


@router.get("/{job_id}", response_model=JobOut, dependencies=[Authorized])
def get_job(job_id: str, store: StoreDep, signer: SignerDep) -> JobOut:
    return job_out(_job(store, job_id), signer)


@router.delete("/{job_id}", response_model=JobOut, dependencies=[Authorized])
def cancel_job(job_id: str, store: StoreDep, jobs: JobsDep, signer: SignerDep) -> JobOut:
    _job(store, job_id)
    row = jobs.cancel(job_id)
    assert row is not None
    return job_out(row, signer)


@router.get("/{job_id}/result", dependencies=[Authorized])
async def get_result(job_id: str, store: StoreDep, registry: RegistryDep, settings: SettingsDep) -> Any:
    """The job's result document; for a log job, the session's semantic map after the replay."""
    row = _job(store, job_id)
    if row.state != "done":
        raise HTTPException(409, f"job_id: job {job_id!r} is {row.state}, not done" + (f": {row.error}" if row.error else ""))
    if row.kind == "log" and row.session:
        from contextlib import asynccontextmanager

        from server.deps import get_live_session
        from server.routes.session_views import get_map

        if store.session(row.session) is None:
            raise HTTPException(404, f"session: session {row.session!r} was deleted")
        async with asynccontextmanager(get_live_session)(registry, row.session) as live:  # held in use meanwhile
            return await get_map(live, store, settings)
    return row.result


async def ticket_or_token(request: Request, job_id: str, ticket: Annotated[str | None, Query()] = None) -> None:
    if is_authorized(request):
        return
    if ticket is None:
        raise HTTPException(401, "ticket: missing (or send the bearer token)")
    problem = request.app.state.signer.check(ticket, f"job:{job_id}")
    if problem:
        raise HTTPException(401, problem)


@router.get(
    "/{job_id}/events", dependencies=[Depends(ticket_or_token)], response_class=StreamingResponse,
    responses={200: {"content": {"text/event-stream": {}}}},
)  # fmt: skip
async def job_events(job_id: str, store: StoreDep) -> StreamingResponse:
    """Server-sent ``progress`` events (JSON like ``GET /api/jobs/{id}``: id, state, progress, error, and a log job's
    ``stage`` when it has one) whenever one of state, progress or stage changes, until the job ends, then ``end``."""
    _job(store, job_id)

    async def stream() -> AsyncIterator[str]:
        last: tuple[str, float, str | None] | None = None
        n = 0
        while True:
            row = store.job(job_id)
            if row is None:
                return
            stage = row.params.get("stage")
            now = (row.state, round(row.progress, 4), stage)
            if now != last:
                n += 1
                data = {"id": row.id, "state": row.state, "progress": row.progress, "error": row.error}
                if stage is not None:
                    data["stage"] = stage
                yield f"id: {n}\nevent: progress\ndata: {json.dumps(data)}\n\n"
                last = now
            if row.state in TERMINAL:
                yield f"event: end\ndata: {json.dumps({'state': row.state})}\n\n"
                return
            await asyncio.sleep(0.2)

    return StreamingResponse(stream(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"})


# -- community jobs: files, localisation, viewer ------------------------------------------------
def _done_communities(store: Store, job_id: str) -> JobRow:
    row = _job(store, job_id)
    if row.kind != "communities":
        raise HTTPException(409, f"job_id: job {job_id!r} is a {row.kind} job, not a communities job")
    if row.state != "done":
        raise HTTPException(409, f"job_id: job {job_id!r} is {row.state}, not done" + (f": {row.error}" if row.error else ""))
    return row


def _job_folder(store: Store, job_id: str) -> Path:
    from server.communities_job import job_files

    folder = job_files(store, job_id)
    if not (folder / "layout.npz").exists():
        raise HTTPException(404, f"job_id: job {job_id!r} kept no result files (it finished before they were kept)")
    return folder


@router.get("/{job_id}/files/{name:path}", dependencies=[Authorized], response_class=FileResponse,
            responses={200: {"content": {"image/png": {}, "application/json": {}, "application/geo+json": {},
                                         "application/octet-stream": {}}}})  # fmt: skip
def get_job_file(job_id: str, name: str, store: StoreDep) -> FileResponse:
    """A file a community job kept (``result["files"]``): pictures, thumbnails, the localisation index."""
    _done_communities(store, job_id)
    folder = _job_folder(store, job_id).resolve()
    path = (folder / name).resolve()
    if not path.is_relative_to(folder) or not path.is_file():
        raise HTTPException(404, f"name: job {job_id!r} has no file {name!r}")
    media = _FILE_TYPES.get(path.suffix, "application/octet-stream")
    return FileResponse(path, media_type=media, filename=f"communities-{job_id}.geojson" if path.suffix == ".geojson" else None)


#: media types of a job's kept files by suffix (anything else is octet-stream)
_FILE_TYPES = {".png": "image/png", ".json": "application/json", ".geojson": "application/geo+json"}


class LocalisedFrame(BaseModel):
    frame: str = Field(description="the uploaded label file's name")
    community: int
    confidence: float = Field(description="the winning community's share of the similarity-weighted vote")
    nearest: str = Field(description="the most similar route frame")
    similarity: float


class LocalisationOut(BaseModel):
    frames: list[LocalisedFrame]


async def _decode(files: list[UploadFile], field: str) -> tuple[list[Any], list[str]]:
    import cv2

    images, names = [], []
    for n, f in enumerate(files):
        name = f.filename or f"#{n}"
        data = await f.read()
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if data else None
        if img is None:
            raise HTTPException(422, f"{field}: {name}: cannot decode as an image")
        images.append(img)
        names.append(name)
    return images, names


@router.post("/{job_id}/localise", response_model=LocalisationOut, dependencies=[Authorized])
async def localise(
    job_id: str, store: StoreDep,
    labels: Annotated[list[UploadFile], File(description="label PNGs (class index per pixel) of the frames")],
    disparity: Annotated[list[UploadFile] | None, File(description="16-bit disparity PNGs, one per label image")] = None,
    depth: Annotated[list[UploadFile] | None, File(description="16-bit depth PNGs in mm, one per label image")] = None,
    camera: Annotated[str | None, Form(description='JSON {"fx", "fy", "cx", "cy", "baseline"}')] = None,
    k: Annotated[int, Form(ge=1, le=1000, description="nearest route frames that vote")] = 10,
) -> LocalisationOut:  # fmt: skip
    """Community and confidence of new frames in a finished community job's map (as ``semmap localise``)."""
    from mapping.urban.localisation import LocalisationIndex, LocalisationInputError, localise_arrays
    from mapping.urban.result_files import INDEX
    from mapping.urban.route import Camera

    _done_communities(store, job_id)
    index_file = _job_folder(store, job_id) / INDEX
    cam = None
    if camera:
        try:
            cam = Camera.model_validate_json(camera)
        except ValidationError as exc:
            err = exc.errors()[0]
            where = ".".join(str(p) for p in err["loc"])
            raise HTTPException(422, f"camera: {where + ': ' if where else ''}{err['msg']}") from None
    if disparity and depth:
        raise HTTPException(422, "depth: give disparity or depth images, not both")
    lab, names = await _decode(labels, "labels")
    disp, disp_names = await _decode(disparity, "disparity") if disparity else (None, None)
    dep, dep_names = await _decode(depth, "depth") if depth else (None, None)

    def run() -> list[Any]:
        index = LocalisationIndex.load(index_file)
        return localise_arrays(index, lab, names=names, depth_names=disp_names or dep_names, disparity=disp, depth=dep,
                               camera=cam, k=k)  # fmt: skip

    try:
        locs = await asyncio.to_thread(run)
    except LocalisationInputError as exc:
        raise HTTPException(422, str(exc)) from None
    return LocalisationOut(frames=[LocalisedFrame(**loc.record(n)) for n, loc in zip(names, locs)])  # type: ignore[arg-type]


class JobViewerOut(BaseModel):
    url: str = Field(description="opens the viewer through the proxy (signed ticket)")
    port: int = Field(description="the viser server's port on the viewer host's loopback (reached through the proxy)")
    expires: int = Field(description="Unix time the ticket in url expires")
    frames: int
    communities: int


def _job_viewers(request: Request):  # type: ignore[no-untyped-def]
    pool = getattr(request.app.state, "job_viewers", None)
    if pool is None:
        raise HTTPException(404, "viewer: viewers are disabled in the server's settings")
    return pool


@router.get("/{job_id}/viewer", response_model=JobViewerOut, dependencies=[Authorized])
def get_job_viewer(job_id: str, request: Request, store: StoreDep, signer: SignerDep) -> JobViewerOut:
    """Start (or find) the viser viewer of a finished community job; ``url`` opens it."""
    _done_communities(store, job_id)
    folder = _job_folder(store, job_id)
    viewer = _job_viewers(request).get(job_id, folder)
    ticket, expires = signer.issue(f"jobviewer:{job_id}")
    from mapping.urban.result_files import ResultLayout

    layout = ResultLayout.load(folder)
    return JobViewerOut(url=f"/api/jobs/{job_id}/viewer/?ticket={ticket}", port=viewer.port, expires=expires,
                        frames=len(layout.names), communities=int(layout.membership.max()) + 1)  # fmt: skip


def _job_viewer_allowed(app: Any, job_id: str, ticket: str | None, cookies: dict[str, str]) -> str | None:
    from server.deps import login_cookie_valid

    if login_cookie_valid(app, cookies):
        return None
    for candidate in (ticket, cookies.get(JOB_VIEWER_COOKIE)):
        if candidate and app.state.signer.check(candidate, f"jobviewer:{job_id}") is None:
            return None
    return "ticket: missing, expired or not for this viewer"


JOB_VIEWER_COOKIE = "semmap_job_viewer"


@router.get("/{job_id}/viewer/", response_class=HTMLResponse, include_in_schema=False)
def job_viewer_page(job_id: str, request: Request, store: StoreDep, ticket: Annotated[str | None, Query()] = None) -> HTMLResponse:
    from server.routes.viewer import viser_client_page

    problem = _job_viewer_allowed(request.app, job_id, ticket, dict(request.cookies))
    if problem:
        raise HTTPException(401, problem)
    _done_communities(store, job_id)
    _job_viewers(request).get(job_id, _job_folder(store, job_id))
    return viser_client_page(ticket, cookie=JOB_VIEWER_COOKIE, socket_path=f"/api/jobs/{job_id}/viewer")


@router.websocket("/{job_id}/viewer")
@router.websocket("/{job_id}/viewer/")
async def job_viewer_socket(websocket: WebSocket, job_id: str) -> None:
    from server.routes.viewer import relay_to_viser

    problem = _job_viewer_allowed(websocket.app, job_id, None, dict(websocket.cookies))
    pool = getattr(websocket.app.state, "job_viewers", None)
    viewer = None if pool is None else pool.existing(job_id)
    if problem or viewer is None:
        await websocket.close(code=4401 if problem else 4404)
        return
    await relay_to_viser(websocket, viewer)
