"""A community result as something to look at and to take away: ``summary.json`` (what the jobs page draws:
the route coloured by community, each community's class histogram, the per-area table) and
``communities.geojson``.

The class histogram of a community is the share of each class among the labelled pixels of its frames' label
images (at most ``per_community`` frames each, evenly spaced in time, so a long route reads a bounded number of
images); unlabelled pixels count for nothing.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from mapping.urban.figures import route_layout
from mapping.urban.result import CommunityResult, communities_geojson, community_runs
from mapping.urban.route import Route

SUMMARY = "summary.json"
GEOJSON = "communities.geojson"
MAX_ROUTE_POINTS = 2000  # the drawn route keeps at most this many frames (evenly spaced)


def class_histograms(route: Route, membership: np.ndarray, *, per_community: int = 40) -> dict[int, dict[str, float]]:
    """Community -> {class name: share of its labelled pixels} (classes with no pixel left out)."""
    names = route.classes.names
    out: dict[int, dict[str, float]] = {}
    for c in sorted(set(membership.tolist())):
        frames = np.flatnonzero(membership == c)
        pick = frames[np.unique(np.linspace(0, len(frames) - 1, min(per_community, len(frames))).round().astype(int))]
        counts = np.zeros(len(names), np.int64)
        for i in pick:
            path = route.frames[int(i)].labels
            lab = None if path is None else cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if lab is None or lab.ndim != 2:
                continue
            counts += np.bincount(lab.ravel(), minlength=len(names))[: len(names)]
        if 0 <= route.classes.unlabelled < len(names):
            counts[route.classes.unlabelled] = 0
        total = int(counts.sum())
        out[int(c)] = {names[k]: round(float(counts[k]) / total, 4) for k in np.flatnonzero(counts)} if total else {}
    return out


def _areas(evaluation: dict[str, Any] | None, truth: dict[str, int] | None) -> list[dict[str, Any]]:
    """One row per ground-truth area: its frames, the community matched to it and the accuracy (Urban Table 1)."""
    if not evaluation or not truth:
        return []
    frames: dict[str, int] = {}
    for a in truth.values():
        frames[str(a)] = frames.get(str(a), 0) + 1
    per_area = evaluation.get("per_area", {})
    matched = evaluation.get("matched", {})
    return [{"area": int(a), "frames": frames.get(a, 0), "community": matched.get(a), "accuracy": acc}
            for a, acc in sorted(per_area.items(), key=lambda kv: int(kv[0]))]  # fmt: skip


def result_summary(route: Route, result: CommunityResult) -> dict[str, Any]:
    """What the jobs page draws (JSON-ready)."""
    names = route.names
    membership = np.array([result.communities[n] for n in names], np.int64)
    poses = np.array([f.pose for f in route.frames]) if route.frames else None
    xy, from_poses = route_layout(poses, len(names))
    keep = np.unique(np.linspace(0, len(names) - 1, min(MAX_ROUTE_POINTS, len(names))).round().astype(int))
    conf = result.confidence or {}
    hist = class_histograms(route, membership)
    communities = []
    for c in sorted(hist):
        members = [n for n, m in zip(names, membership) if m == c]
        mean_conf = float(np.mean([conf[n] for n in members])) if conf else None
        communities.append({"community": c, "frames": len(members), "mean_confidence": mean_conf, "classes": hist[c]})
    return {
        "route": {"xy": [[round(float(x), 3), round(float(y), 3)] for x, y in xy[keep]],
                  "community": membership[keep].tolist(), "from_poses": bool(from_poses)},
        "communities": communities,
        "areas": _areas(result.evaluation, route.truth),
        "mean_per_area": (result.evaluation or {}).get("mean_per_area"),
    }  # fmt: skip


def local_geojson(route: Route, result: CommunityResult) -> dict[str, Any]:
    """As :func:`~mapping.urban.result.communities_geojson` but in the route's local metric frame (a route
    without GNSS, or laid out along the frame index): ``"frame": "local"``, ``"units": "m"``."""
    names = route.names
    membership = np.array([result.communities[n] for n in names], np.int64)
    poses = np.array([f.pose for f in route.frames]) if route.frames else None
    xy, from_poses = route_layout(poses, len(names))
    local = [[round(float(x), 3), round(float(y), 3)] for x, y in xy[:, :2]]
    features = []
    for c in sorted(set(membership.tolist())):
        runs = community_runs(membership, c, local)
        features.append({"type": "Feature", "geometry": {"type": "MultiLineString", "coordinates": runs},
                         "properties": {"community": int(c), "frames": int(np.count_nonzero(membership == c))}})  # fmt: skip
    return {"type": "FeatureCollection", "frame": "local" if from_poses else "frame index layout", "units": "m",
            "features": features}  # fmt: skip


def write_summary_files(out: Path, route: Route, result: CommunityResult) -> list[str]:
    """Write ``summary.json`` and ``communities.geojson`` (longitude/latitude when the route has GNSS, else
    local metres); returns their names."""
    (out / SUMMARY).write_text(json.dumps(result_summary(route, result)))
    gj = communities_geojson(result, route) if route.gnss_origin is not None else local_geojson(route, result)
    (out / GEOJSON).write_text(json.dumps(gj) + "\n")
    return [SUMMARY, GEOJSON]
