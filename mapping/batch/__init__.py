"""Scale-out on Dask distributed: many tours mapped in parallel, blocked similarity graphs (docs/scale-out.md)."""

from __future__ import annotations

from mapping.batch.engine import engine_client
from mapping.batch.tours import TourResult, map_batch, tour_inputs

__all__ = ["TourResult", "engine_client", "map_batch", "tour_inputs"]
