"""The keys of the config layout before the sections followed Algorithm 1's steps, and where each lives now.

Until the regrouping, ``topology`` held edge proposals, region matches, closure verification, place recognition,
merges, search windows and the robust back end, and ``bisection`` held region creation and the doorway evidence
(docs/config.md). Config files, ``--set SECTION.FIELD=VALUE`` options and the config exported in semantic maps
written then still load: :class:`mapping.config.SemmapConfig` moves every old key to its new place with
:func:`upgrade_legacy_keys` before validating. One table: add a row here when a field moves.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

#: Old dotted key -> new dotted key.
LEGACY_KEYS: dict[str, str] = {
    # step 1, the new node and its odometry edge
    "topology.register_consecutive": "nodes.register_consecutive",
    # step 1a, region allocation (eq. 6)
    "bisection.alpha": "regions.alpha",
    "bisection.door_alpha": "regions.door_alpha",
    "bisection.open_alpha": "regions.open_alpha",
    "topology.min_region_nodes": "regions.min_nodes",
    "bisection.similarity": "regions.similarity",
    "bisection.overlap_radius": "regions.overlap_radius",
    "bisection.visibility_margin": "regions.visibility_margin",
    "bisection.visibility_aperture": "regions.visibility_aperture",
    "bisection.visibility_open_range": "regions.visibility_open_range",
    "bisection.area_resolution": "regions.area_resolution",
    "bisection.area_max_range": "regions.area_max_range",
    "topology.baseline": "regions.baseline",
    "topology.baseline_region_nodes": "regions.baseline_nodes",
    # doorway evidence (read by 1a and 1c)
    "bisection.door_width": "doorways.width",
    "bisection.door_slab": "doorways.slab",
    # step 1b, edge proposals (eq. 7-11)
    "topology.gamma": "edges.gamma",
    "topology.edge_radius": "edges.radius",
    "topology.edge_distance": "edges.distance",
    "topology.semantic_prior_floor": "edges.semantic_prior_floor",
    "topology.max_edge_proposals": "edges.max_proposals",
    "topology.current_proposals_every": "edges.current_proposals_every",
    "topology.finish_proposals": "edges.finish_proposals",
    # step 1b, appearance proposals
    "topology.place_recognition": "place_recognition.enabled",
    "topology.place_max_distance": "place_recognition.max_distance",
    "topology.place_min_separation": "place_recognition.min_separation",
    "topology.place_candidates": "place_recognition.candidates",
    "topology.place_prior": "place_recognition.prior",
    # step 1b, the region match's search window
    "topology.search_xy_min": "search_window.xy_min",
    "topology.search_xy_max": "search_window.xy_max",
    "topology.search_theta_min_deg": "search_window.theta_min_deg",
    "topology.search_theta_max_deg": "search_window.theta_max_deg",
    "topology.search_grow_xy_max": "search_window.grow_xy_max",
    "topology.search_grow_theta_max_deg": "search_window.grow_theta_max_deg",
    # step 1b, the scan-match check
    "topology.region_scan_nodes": "region_match.scan_nodes",
    "topology.region_match_fitness": "region_match.fitness",
    "topology.accept_degenerate": "region_match.accept_degenerate",
    "topology.degenerate_sigma": "region_match.degenerate_sigma",
    "topology.edge_sigma_xy": "region_match.sigma_xy",
    "topology.edge_sigma_theta": "region_match.sigma_theta",
    "topology.match_workers": "region_match.workers",
    # step 1b, closure verification
    "topology.closure_chi2": "closures.residual_chi2",
    "topology.closure_pcm_chi2": "closures.pcm_chi2",
    "topology.closure_odometry_sigma_scale": "closures.odometry_sigma_scale",
    "topology.closure_refuted_log_weight": "closures.refuted_log_weight",
    "topology.closure_submap_fitness": "closures.submap_fitness",
    "topology.closure_submap_nodes": "closures.submap_nodes",
    "topology.closure_chain_nodes": "closures.chain_nodes",
    "topology.closure_ambiguity_radius": "closures.ambiguity_radius",
    "topology.closure_ambiguity_ratio": "closures.ambiguity_ratio",
    "topology.closure_conflict_max": "closures.conflict_max",
    "topology.closure_node_conflict_max": "closures.node_conflict_max",
    "topology.closure_conflict_mode": "closures.conflict_mode",
    "topology.closure_conflict_run": "closures.conflict_run",
    "topology.closure_free_misses": "closures.free_misses",
    "topology.closure_free_clearance": "closures.free_clearance",
    "topology.closure_odometry_chi2": "closures.odometry_chi2",
    # step 1c, merges
    "topology.merge_overlap": "merge.overlap",
    "topology.merge_radius": "merge.radius",
    "topology.merge_adjacent_overlap": "merge.adjacent_overlap",
    "topology.merge_adjacent_similarity": "merge.adjacent_similarity",
    "topology.merge_edge_similarity": "merge.edge_similarity",
    "topology.merge_door_refusal": "merge.door_refusal",
    # step 2, the metric update
    "topology.refresh_every": "pose_graph.refresh_every",
    "topology.robust_backend": "robust_backend.method",
    "topology.robust_chi2": "robust_backend.chi2",
    "topology.closure_likelihood_scale": "robust_backend.likelihood_scale",
    "topology.robust_odometry_sigma_scale": "robust_backend.odometry_sigma_scale",
}

#: Old keys whose field is gone -> the one value still accepted (the behaviour the code keeps).
REMOVED_KEYS: dict[str, Any] = {
    "topology.window_covariance": "summed",
}

#: Old sections with no field of their own left.
_OLD_SECTIONS = frozenset(k.split(".")[0] for k in (*LEGACY_KEYS, *REMOVED_KEYS)) - {
    v.split(".")[0] for v in LEGACY_KEYS.values()
}


def upgrade_legacy_keys(data: Mapping[str, Any]) -> dict[str, Any]:
    """``data`` (a nested config dict) with every old key at its new place; raises ``ValueError`` naming the
    key for a removed field set to another value, an unknown key of an old section, or a key given both ways."""
    out = dict(data)
    moved: dict[str, dict[str, tuple[str, Any]]] = {}
    for section in sorted(k.split(".")[0] for k in (*LEGACY_KEYS, *REMOVED_KEYS)):
        fields = out.get(section)
        if not isinstance(fields, Mapping):
            continue
        rest = dict(fields)
        for name in list(rest):
            key = f"{section}.{name}"
            if key in REMOVED_KEYS:
                value = rest.pop(name)
                if value != REMOVED_KEYS[key]:
                    raise ValueError(f"{key}: removed; only {REMOVED_KEYS[key]!r} (what the code does) is accepted")
            elif key in LEGACY_KEYS:
                new_section, new_name = LEGACY_KEYS[key].split(".")
                moved.setdefault(new_section, {})[new_name] = (key, rest.pop(name))
            elif section in _OLD_SECTIONS:
                raise ValueError(f"{key}: not a config key (docs/config.md lists the sections and the old keys)")
        if section in _OLD_SECTIONS:
            del out[section]
        else:
            out[section] = rest
    for section, fields in moved.items():
        given = out.get(section) or {}
        # A section given as a model counts with the fields it was given (its defaults yield to the old key).
        current = dict(given) if isinstance(given, Mapping) else {k: getattr(given, k) for k in given.model_fields_set}
        for name, (old, value) in fields.items():
            if name in current:
                raise ValueError(f"{section}.{name}: given twice (also as the old key {old})")
            current[name] = value
        out[section] = current
    return out
