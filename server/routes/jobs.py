"""``/api/jobs``: background job state, its server-sent progress events, results, cancel."""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, File, Form, HTTPException, Query, Request, UploadFile
from fastapi.responses import StreamingResponse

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
    )  # fmt: skip


@router.post("/communities", status_code=202, response_model=JobCreated, dependencies=[Authorized])
def post_communities(
    store: StoreDep, jobs: JobsDep, settings: SettingsDep, signer: SignerDep,
    file: Annotated[UploadFile, File(description="a route folder as .zip/.tar.gz")],
    descriptor: Annotated[Literal["case1", "case2", "case3", "case4"] | None, Form()] = None,
    similarity: Annotated[Literal["l2", "sad", "jaccard"] | None, Form()] = None,
    algorithm: Annotated[Literal["leiden", "louvain"] | None, Form()] = None,
    resolution: Annotated[float | None, Form(gt=0.0)] = None,
    graph: Annotated[Literal["dense", "knn"] | None, Form()] = None,
    seed: Annotated[int | None, Form(ge=0)] = None,
) -> JobCreated:  # fmt: skip
    """Semantic communities of an urban route (``urban-route.md``) as a background job."""
    from mapping.config import UrbanConfig

    filename = file.filename or ""
    suffix = next((s for s in (".tar.gz", ".tgz", ".tar", ".zip") if filename.lower().endswith(s)), None)
    if suffix is None:
        raise HTTPException(422, f"file: {filename!r} is not a .zip/.tar.gz route folder")
    given = {"descriptor": descriptor, "similarity": similarity, "algorithm": algorithm,
             "resolution": resolution, "graph": graph, "seed": seed}  # fmt: skip
    chosen = {k: v for k, v in given.items() if v is not None}
    try:
        UrbanConfig(**chosen)
    except ValueError as exc:
        raise HTTPException(422, f"settings: {exc}") from None
    try:
        name, size = store.put_blob(file.file, suffix=suffix, limit=settings.max_upload_bytes)
    except ValueError as exc:
        raise HTTPException(413, f"file: {exc}") from None
    job = jobs.create("communities", session=None, blob=name, params={"filename": filename, "settings": chosen})
    ticket, _ = signer.issue(f"job:{job}")
    return JobCreated(job=job, events_url=f"/api/jobs/{job}/events?ticket={ticket}")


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
def get_result(job_id: str, store: StoreDep, registry: RegistryDep) -> Any:
    """The job's result document; for a log job, the session's semantic map after the replay."""
    row = _job(store, job_id)
    if row.state != "done":
        raise HTTPException(409, f"job_id: job {job_id!r} is {row.state}, not done" + (f": {row.error}" if row.error else ""))
    if row.kind == "log" and row.session:
        from server.routes.session_views import get_map

        live = registry.get(row.session)
        if live is None:
            raise HTTPException(404, f"session: session {row.session!r} was deleted")
        return get_map(live, store)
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
    """Server-sent ``progress`` events (JSON like ``GET /api/jobs/{id}``) until the job ends, then ``end``."""
    _job(store, job_id)

    async def stream() -> AsyncIterator[str]:
        last: tuple[str, float] | None = None
        n = 0
        while True:
            row = store.job(job_id)
            if row is None:
                return
            now = (row.state, round(row.progress, 4))
            if now != last:
                n += 1
                data = {"id": row.id, "state": row.state, "progress": row.progress, "error": row.error}
                yield f"id: {n}\nevent: progress\ndata: {json.dumps(data)}\n\n"
                last = now
            if row.state in TERMINAL:
                yield f"event: end\ndata: {json.dumps({'state': row.state})}\n\n"
                return
            await asyncio.sleep(0.2)

    return StreamingResponse(stream(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"})
