"""The result document of a community job (spec/urban-route.md) and its GeoJSON map.

Contract fields: ``communities``, ``modularity``, ``algorithm``, ``implementation``, ``resolution``,
``descriptor``, ``similarity``, ``graph``, ``seed``. Documented extras (optional, additive):
``confidence`` (per frame, share of seed runs agreeing), ``n_communities``, ``sweep`` (γ, modularity,
communities, stability for each swept γ, with ``chosen``), ``knn``, ``temporal_window``,
``temporal_weight`` and ``resolution_rule`` (how the graph was weighted and γ chosen), ``n_seeds``,
``monocular`` (the centroid fallback used, when some frame had no depth), ``timings`` (seconds per stage) and ``evaluation`` (per-area accuracy when the route has truth).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from mapping.urban.route import Route, enu_to_gnss


class SweepEntry(BaseModel):
    model_config = ConfigDict(extra="forbid")
    resolution: float
    modularity: float
    n_communities: int
    stability: float
    chosen: bool = False


class CommunityResult(BaseModel):
    """Each frame's community and every setting needed to reproduce it."""

    model_config = ConfigDict(extra="forbid")
    communities: dict[str, int]
    modularity: float
    algorithm: Literal["leiden", "louvain"]
    implementation: Literal["igraph", "leidenalg"]
    resolution: float
    descriptor: str
    similarity: Literal["l2", "sad", "jaccard"]
    graph: Literal["dense", "knn"]
    seed: int
    # Extras (documented in docs/urban.md).
    confidence: dict[str, float] | None = None
    n_communities: int | None = None
    sweep: list[SweepEntry] | None = None
    knn: int | None = None
    temporal_window: int | None = None
    temporal_weight: float | None = None  # weight of the window's edges (× similarity) in the clustered graph
    resolution_rule: Literal["modularity", "revisit_modularity"] | None = None  # how the sweep chose γ
    n_seeds: int | None = None
    monocular: Literal["image_plane", "flat_ground"] | None = None  # centroid fallback, when some frame had no depth
    timings: dict[str, float] = Field(default_factory=dict)
    evaluation: dict[str, object] | None = None

    def write(self, path: str | Path) -> None:
        Path(path).write_text(self.model_dump_json(indent=1, exclude_none=True) + "\n")

    @classmethod
    def read(cls, path: str | Path) -> CommunityResult:
        return cls.model_validate_json(Path(path).read_text())


def community_runs(membership: np.ndarray, community: int, coords: list[list[float]]) -> list[list[list[float]]]:
    """The consecutive runs of frames in ``community`` as MultiLineString coordinates (``coords[i]`` for frame
    i); a run of one frame repeats its position, since a LineString needs two."""
    runs: list[list[list[float]]] = []
    current: list[list[float]] = []
    for i, ci in enumerate(membership):
        if ci == community:
            current.append(coords[i])
        elif current:
            runs.append(current)
            current = []
    if current:
        runs.append(current)
    return [r if len(r) > 1 else r * 2 for r in runs]


def communities_geojson(result: CommunityResult, route: Route) -> dict[str, object]:
    """One GeoJSON Feature per community: a MultiLineString of its consecutive runs of frames,
    coordinates ``[lon, lat]`` (GeoJSON order). Needs a GNSS route; raises ValueError otherwise."""
    if route.gnss_origin is None:
        raise ValueError("the route has no GNSS poses: GeoJSON needs latitude/longitude")
    enu = np.array([f.pose[:3] for f in route.frames])
    lla = enu_to_gnss(enu, route.gnss_origin)
    comm = np.array([result.communities[f.name] for f in route.frames])
    lonlat = [[round(float(lon), 8), round(float(lat), 8)] for lat, lon in lla[:, :2]]
    features: list[dict[str, object]] = []
    for c in sorted(set(comm.tolist())):
        runs = community_runs(comm, c, lonlat)
        conf = [result.confidence[f.name] for f, ci in zip(route.frames, comm) if ci == c] if result.confidence else []
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "MultiLineString", "coordinates": runs},
                "properties": {
                    "community": int(c),
                    "frames": int(np.count_nonzero(comm == c)),
                    "mean_confidence": float(np.mean(conf)) if conf else None,
                },
            }
        )
    return {"type": "FeatureCollection", "features": features}


def write_geojson(result: CommunityResult, route: Route, path: str | Path) -> None:
    Path(path).write_text(json.dumps(communities_geojson(result, route)) + "\n")
