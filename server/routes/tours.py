"""``/api/sessions/{id}/simulate``: a simulated guided tour replayed into a session (the page's "run tour")."""

from __future__ import annotations

import io
import tempfile
from pathlib import Path

import numpy as np
from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, ConfigDict, Field

from server.deps import Authorized, JobsDep, LiveSessionDep, SettingsDep, SignerDep, StoreDep
from server.models import JobCreated

router = APIRouter(prefix="/api/sessions", tags=["tours"], dependencies=[Authorized])


class SimulateIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    seed: int = Field(0, ge=0, description="seeds the generated floor and the tour")
    rooms: int = Field(1, ge=1, le=20, description="rooms the tour visits")
    speed: float = Field(0.0, ge=0.0, le=1000.0, description="replay pace: tour seconds per wall second; 0 = at once")


@router.post("/{session_id}/simulate", status_code=202, response_model=JobCreated)
def simulate(
    body: SimulateIn, live: LiveSessionDep, store: StoreDep, jobs: JobsDep, settings: SettingsDep, signer: SignerDep
) -> JobCreated:
    """Simulate a narrated tour of a generated floor and replay it as a log job (same as uploading its tour.jsonl)."""
    from mapping.config import SimulationConfig
    from mapping.simulation.generated_floor import generated_floor
    from mapping.simulation.simulator import simulate_tour

    tour = simulate_tour(
        generated_floor(seed=body.seed), config=SimulationConfig(tour_rooms=body.rooms),
        rng=np.random.default_rng(body.seed),
    )  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="semmap-sim-") as tmp:
        folder = tour.write(Path(tmp) / "tour")
        data = (Path(folder) / "tour.jsonl").read_bytes()
    try:
        name, size = store.put_blob(io.BytesIO(data), suffix=".jsonl", limit=settings.max_upload_bytes)
    except ValueError as exc:
        raise HTTPException(413, f"rooms: the simulated tour is {exc}") from None
    params = {"filename": f"simulated-seed{body.seed}-rooms{body.rooms}.jsonl", "bytes": size, "speed": body.speed}
    job = jobs.create("log", session=live.row.id, blob=name, params=params)
    ticket, _ = signer.issue(f"job:{job}")
    return JobCreated(job=job, events_url=f"/api/jobs/{job}/events?ticket={ticket}")
