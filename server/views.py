"""Read-only views of a session's mapper for the API: the current region, "where is X", particles."""

from __future__ import annotations

from typing import Any

import numpy as np

from mapping.semantic_graph import SemanticGraphMapper
from server.models import RegionSummary


def _named(names: tuple[str, ...], probs: np.ndarray) -> dict[str, float]:
    total = float(np.sum(probs))
    return {n: float(p) / total for n, p in zip(names, probs)} if total > 0 else {}


def region_summary(mapper: SemanticGraphMapper, region: int) -> RegionSummary:
    ml = mapper.ml_particle()
    sem = ml.semantics
    cat = _named(sem.categories, sem.category_distribution(region))
    lab = _named(sem.labels, sem.label_distribution(region))
    return RegionSummary(
        region=region,
        nodes=len(ml.topology.members[region]),
        category=cat,
        labels=lab,
        top_category=max(cat, key=lambda k: cat[k]) if cat else "",
        top_label=max(lab, key=lambda k: lab[k]) if lab else "",
    )


def current_region(mapper: SemanticGraphMapper) -> RegionSummary | None:
    """The ML particle's region of the newest node (where the robot is), or None before the first node."""
    if not mapper.nodes:
        return None
    ml = mapper.ml_particle()
    return region_summary(mapper, ml.topology.region_of[mapper.nodes[-1].id])


def all_regions(mapper: SemanticGraphMapper) -> list[RegionSummary]:
    if not mapper.nodes:
        return []
    return [region_summary(mapper, r) for r in mapper.ml_particle().topology.regions()]


def label_snapshot(mapper: SemanticGraphMapper) -> dict[int, np.ndarray]:
    if not mapper.nodes:
        return {}
    ml = mapper.ml_particle()
    return {r: ml.semantics.label_distribution(r).copy() for r in ml.topology.regions()}


def changed_regions(before: dict[int, np.ndarray], after: dict[int, np.ndarray], *, tol: float = 1e-9) -> list[int]:
    """Regions whose label distribution moved (or that are new)."""
    out = []
    for r, dist in after.items():
        old = before.get(r)
        if old is None or old.shape != dist.shape or float(np.max(np.abs(old - dist))) > tol:
            out.append(r)
    return sorted(out)


def where_is(mapper: SemanticGraphMapper, label: str) -> list[dict[str, Any]]:
    """Regions ranked by p(label = ``label``) under the ML particle, with their mean position."""
    ml = mapper.ml_particle()
    sem = ml.semantics
    if label not in sem.labels:
        raise KeyError(label)
    j = sem.labels.index(label)
    out = []
    for r in ml.topology.regions():
        members = ml.topology.members[r]
        centre = ml.est[members, :2].mean(axis=0) if len(ml.est) else np.zeros(2)
        out.append({"region": r, "p": float(sem.label_distribution(r)[j]), "centre": [float(c) for c in centre]})
    out.sort(key=lambda d: (-d["p"], d["region"]))
    return out


def particles_view(mapper: SemanticGraphMapper) -> dict[str, Any]:
    w = mapper.weights()
    ml = mapper.ml_particle() if mapper.particles else None
    return {
        "ess": mapper.ess_history[-1] if mapper.ess_history else float(len(mapper.particles)),
        "ess_history": [float(e) for e in mapper.ess_history],
        "resamples": mapper.resamples,
        "ml": ml.id if ml is not None else None,
        "particles": [
            {
                "id": p.id,
                "weight": float(w[i]),
                "log_weight": float(p.cumulative),
                "regions": len(p.topology.members),
                "region_edges": [list(e) for e in sorted(p.topology.adjacency())],
                "region_sizes": {str(r): len(m) for r, m in sorted(p.topology.members.items())},
                "edges_tried": p.edges_tried,
                "edges_accepted": p.edges_accepted,
                "merges": p.merges,
            }
            for i, p in enumerate(mapper.particles)
        ],
    }


def map_document(mapper: SemanticGraphMapper, digest: str) -> dict[str, Any] | None:
    """The semantic-map document as JSON-ready data, or None before the first node."""
    from mapping.map_export import semantic_map

    return semantic_map(mapper, input_digest=digest).to_dict() if mapper.nodes else None


def trajectory_text(mapper: SemanticGraphMapper) -> str:
    from mapping.io.tum import format_tum_line
    from mapping.map_export import trajectory

    traj = trajectory(mapper)
    return "".join(format_tum_line(float(t), p) + "\n" for t, p in zip(traj.t, traj.poses))


def grid_image(mapper: SemanticGraphMapper, resolution: float) -> tuple[np.ndarray, np.ndarray] | None:
    from mapping.map_export import occupancy_grid

    return occupancy_grid(mapper, resolution=resolution) if mapper.nodes else None


def where_or_vocabulary(mapper: SemanticGraphMapper, label: str) -> tuple[list[dict[str, Any]] | None, tuple[str, ...]]:
    """``where_is`` or, for an unknown label, None and the known labels."""
    if not mapper.nodes:
        return [], ()
    try:
        return where_is(mapper, label), ()
    except KeyError:
        return None, tuple(mapper.ml_particle().semantics.labels)
