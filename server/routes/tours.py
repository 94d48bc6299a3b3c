"""``/api/sessions/{id}/simulate``: a simulated guided tour replayed into a session (the page's "run tour")."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, ConfigDict, Field

from server.deps import Authorized, JobsDep, SignerDep, StoreDep
from server.models import JobCreated

router = APIRouter(prefix="/api/sessions", tags=["tours"], dependencies=[Authorized])


class SimulateIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    seed: int = Field(0, ge=0, description="seeds the generated floor and the tour")
    rooms: int = Field(1, ge=1, le=20, description="rooms the tour visits")
    speed: float = Field(0.0, ge=0.0, le=1000.0, description="replay pace: tour seconds per wall second; 0 = at once")


@router.post("/{session_id}/simulate", status_code=202, response_model=JobCreated)
def simulate(session_id: str, body: SimulateIn, store: StoreDep, jobs: JobsDep, signer: SignerDep) -> JobCreated:
    """Simulate a narrated tour of a generated floor and replay it as a log job (same as uploading its tour.jsonl).

    Answers at once: the simulation runs in the job (``server.simulated_tours``), which then replays it."""
    if store.session(session_id) is None:
        raise HTTPException(404, f"session_id: no session {session_id!r}")
    params = {
        "filename": f"simulated-seed{body.seed}-rooms{body.rooms}.jsonl", "speed": body.speed,
        "simulate": {"seed": body.seed, "rooms": body.rooms},
    }  # fmt: skip
    job = jobs.create("log", session=session_id, blob=None, params=params)
    ticket, _ = signer.issue(f"job:{job}")
    return JobCreated(job=job, events_url=f"/api/jobs/{job}/events?ticket={ticket}")
