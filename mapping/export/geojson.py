"""The semantic map as a GeoJSON FeatureCollection (RFC 7946 structure) in the map frame, in metres.

Coordinates are the map frame's ``x, y`` in metres, not longitude/latitude (the map has no geographic anchor);
the collection says so in its foreign members ``frame`` and ``units``. Features, each with ``properties.kind``:

* ``region``: a Polygon, the convex hull of discs of :data:`REGION_PAD_M` around the region's nodes (so a
  one-node region is a polygon too), with its category and label distributions and their most likely values;
* ``region_edge``: a LineString between the two regions' node centroids;
* ``node``: a Point per topology node with its time, heading and region;
* ``trajectory``: one LineString of the corrected per-scan trajectory (when it has two poses or more).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mapping.io.tum import Trajectory
from mapping.semantic_map import SemanticMap

REGION_PAD_M = 0.5  # radius of the disc around each node whose hull is the region's polygon
_DISC_SIDES = 12


def _hull(points: NDArray[np.float64]) -> list[list[float]]:
    """Counter-clockwise convex hull (monotone chain), closed (first point repeated at the end)."""
    pts = sorted({(float(x), float(y)) for x, y in points})

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    upper: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    ring = lower[:-1] + upper[:-1]
    return [[x, y] for x, y in ring + ring[:1]]


def region_polygon(centres: NDArray[np.float64], pad: float = REGION_PAD_M) -> list[list[float]]:
    """The closed counter-clockwise ring around discs of radius ``pad`` at ``centres`` ``(N, 2)``."""
    a = np.linspace(0.0, 2 * np.pi, _DISC_SIDES, endpoint=False)
    disc = pad * np.column_stack([np.cos(a), np.sin(a)])
    return _hull((centres[:, None, :] + disc[None, :, :]).reshape(-1, 2))


def _top(d: dict[str, float]) -> str:
    return max(d, key=lambda k: d[k]) if d else ""


def geojson(doc: SemanticMap, traj: Trajectory) -> dict[str, Any]:
    """The FeatureCollection (JSON-ready)."""
    pos = {n.id: np.array(n.pose[:2]) for n in doc.nodes}
    features: list[dict[str, Any]] = []
    centre: dict[int, list[float]] = {}
    for r in doc.regions:
        pts = np.array([pos[i] for i in r.nodes])
        centre[r.id] = [float(v) for v in pts.mean(axis=0)]
        features.append({
            "type": "Feature", "id": f"region-{r.id}",
            "geometry": {"type": "Polygon", "coordinates": [region_polygon(pts)]},
            "properties": {"kind": "region", "region": r.id, "nodes": list(r.nodes), "centre": centre[r.id],
                           "category": r.category, "labels": r.labels,
                           "top_category": _top(r.category), "top_label": _top(r.labels)},
        })  # fmt: skip
    for a, b in doc.region_edges:
        features.append({
            "type": "Feature", "id": f"region-edge-{a}-{b}",
            "geometry": {"type": "LineString", "coordinates": [centre[a], centre[b]]},
            "properties": {"kind": "region_edge", "regions": [a, b]},
        })  # fmt: skip
    for n in doc.nodes:
        features.append({
            "type": "Feature", "id": f"node-{n.id}",
            "geometry": {"type": "Point", "coordinates": [float(n.pose[0]), float(n.pose[1])]},
            "properties": {"kind": "node", "node": n.id, "t": n.t, "theta": n.pose[2], "region": n.region},
        })  # fmt: skip
    if len(traj) >= 2:
        features.append({
            "type": "Feature", "id": "trajectory",
            "geometry": {"type": "LineString", "coordinates": [[float(x), float(y)] for x, y, _ in traj.poses]},
            "properties": {"kind": "trajectory", "t": [float(traj.t[0]), float(traj.t[-1])], "poses": len(traj)},
        })  # fmt: skip
    return {"type": "FeatureCollection", "frame": doc.frame, "units": "m", "features": features}


def geojson_bytes(doc: SemanticMap, traj: Trajectory) -> bytes:
    return json.dumps(geojson(doc, traj), separators=(",", ":")).encode()
