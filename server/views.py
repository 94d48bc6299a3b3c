"""Read-only views of a session's map for the API: the current region, "where is X", particles.

Each is ``fn(snapshot, ...)`` on the mapper's :class:`~mapping.snapshot.MapSnapshot`, run in the mapper's host
(:mod:`server.mapper_host`); only its result crosses the process boundary.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mapping.snapshot import MapSnapshot
from server.models import RegionSummary


def _named(names: tuple[str, ...], probs: np.ndarray) -> dict[str, float]:
    total = float(np.sum(probs))
    return {n: float(p) / total for n, p in zip(names, probs)} if total > 0 else {}


def region_summary(snap: MapSnapshot, region: int) -> RegionSummary:
    ml = snap.ml
    r = ml.region(region)
    cat = _named(ml.categories, r.category)
    lab = _named(ml.labels, r.labels)
    return RegionSummary(
        region=region,
        nodes=len(r.nodes),
        category=cat,
        labels=lab,
        top_category=max(cat, key=lambda k: cat[k]) if cat else "",
        top_label=max(lab, key=lambda k: lab[k]) if lab else "",
    )


def current_region(snap: MapSnapshot) -> RegionSummary | None:
    """The ML particle's region of the newest node (where the robot is), or None before the first node."""
    if not snap.nodes:
        return None
    return region_summary(snap, snap.ml.region_of[snap.nodes[-1].id])


def all_regions(snap: MapSnapshot) -> list[RegionSummary]:
    if not snap.nodes:
        return []
    return [region_summary(snap, r.id) for r in snap.ml.regions]


def particles_view(snap: MapSnapshot) -> dict[str, Any]:
    return {
        "ess": snap.ess_history[-1] if snap.ess_history else float(len(snap.particles)),
        "ess_history": list(snap.ess_history),
        "resamples": snap.resamples,
        "ml": snap.ml.id if snap.particles else None,
        "particles": [
            {
                "id": p.id,
                "weight": p.weight,
                "log_weight": p.log_weight,
                "regions": len(p.regions),
                "region_edges": [list(e) for e in p.region_edges],
                "region_sizes": {str(r.id): len(r.nodes) for r in p.regions},
                "edges_tried": p.edges_tried,
                "edges_accepted": p.edges_accepted,
                "merges": p.merges,
            }
            for p in snap.particles
        ],
    }


def map_document(snap: MapSnapshot, digest: str) -> dict[str, Any] | None:
    """The semantic-map document as JSON-ready data, or None before the first node."""
    from mapping.map_export import semantic_map

    return semantic_map(snap, input_digest=digest).to_dict() if snap.nodes else None


def trajectory_text(snap: MapSnapshot) -> str:
    from mapping.io.tum import format_tum_line
    from mapping.map_export import trajectory

    traj = trajectory(snap)
    return "".join(format_tum_line(float(t), p) + "\n" for t, p in zip(traj.t, traj.poses))


def grid_image(snap: MapSnapshot, resolution: float) -> tuple[np.ndarray, np.ndarray] | None:
    from mapping.map_export import occupancy_grid

    return occupancy_grid(snap, resolution=resolution) if snap.nodes else None
