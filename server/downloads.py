"""The map downloads of ``GET /api/sessions/{id}/map?format=``: the exported documents (read from the
mapper's snapshot as the other routes read them) turned into files by :mod:`mapping.export`, off the event loop."""

from __future__ import annotations

import numpy as np

from mapping.export.geojson import geojson_bytes
from mapping.export.occupancy import occupancy_archive
from mapping.export.spark_dsg_json import spark_dsg_json
from mapping.export.tum import tum_text
from mapping.io.tum import Trajectory
from mapping.semantic_map import SemanticMap
from mapping.snapshot import MapSnapshot


def trajectory_view(snap: MapSnapshot) -> Trajectory:
    """The corrected per-scan trajectory (a snapshot read, like ``server.views``)."""
    from mapping.map_export import trajectory

    return trajectory(snap)


def map_download(fmt: str, doc_json: bytes, traj: Trajectory | None) -> bytes:
    """``geojson``, ``tum`` or ``spark-dsg`` from the semantic-map JSON and the trajectory."""
    if fmt == "tum" and traj is not None:
        return tum_text(traj).encode()
    doc = SemanticMap.from_json(doc_json.decode(), source="map")
    if fmt == "geojson" and traj is not None:
        return geojson_bytes(doc, traj)
    if fmt == "spark-dsg":
        return spark_dsg_json(doc)
    raise ValueError(f"format: {fmt!r} is not a map_download format")


def occupancy_download(grid: tuple[np.ndarray, np.ndarray], resolution: float) -> bytes:
    return occupancy_archive(grid[0], grid[1], resolution)
