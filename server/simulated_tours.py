"""The simulated guided tour of ``POST /api/sessions/{id}/simulate``, made inside its log job (not the request)."""

from __future__ import annotations

import io
import tempfile
from pathlib import Path

import numpy as np

from mapping.errors import SemmapError
from server.store import Store

#: The largest simulated tour.jsonl stored (20 rooms is a few MB; the bound only guards the blob store).
MAX_TOUR_BYTES = 1 << 30


def store_simulated_tour(store: Store, *, seed: int, rooms: int) -> tuple[str, int]:
    """Simulate a narrated tour of ``generated_floor(seed)`` visiting ``rooms`` rooms; store its ``tour.jsonl`` as
    a blob. Returns the blob's name and size (the same seed and rooms give the same bytes, hence the same blob)."""
    from mapping.config import SimulationConfig
    from mapping.simulation.generated_floor import generated_floor
    from mapping.simulation.simulator import simulate_tour

    tour = simulate_tour(
        generated_floor(seed=seed), config=SimulationConfig(tour_rooms=rooms), rng=np.random.default_rng(seed)
    )
    with tempfile.TemporaryDirectory(prefix="sim-", dir=store.tmp_dir) as tmp:  # swept at start if killed
        folder = tour.write(Path(tmp) / "tour")
        data = (Path(folder) / "tour.jsonl").read_bytes()
    try:
        return store.put_blob(io.BytesIO(data), suffix=".jsonl", limit=MAX_TOUR_BYTES)
    except ValueError as exc:
        raise SemmapError(f"rooms: the simulated tour is {exc}") from None
