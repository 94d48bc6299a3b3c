"""Outputs of a mapping run: the semantic-map document, the per-scan trajectory, an occupancy grid.

All of them describe the maximum-likelihood particle (highest cumulative log-weight) and read only the
mapper's published :class:`~mapping.snapshot.MapSnapshot`; each takes the snapshot or anything with a
``snapshot()`` method (a :class:`~mapping.semantic_graph.SemanticGraphMapper`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

import mapping
from mapping.events import ScanEvent
from mapping.geometry import compose
from mapping.io.tum import Trajectory
from mapping.semantic_map import MapCandidateRegion, MapNode, MapRegion, ParticleSummary, Provenance, SemanticMap
from mapping.snapshot import MapSnapshot, ParticleSnapshot

FloatArray = NDArray[np.float64]
_MIN_LABEL_MASS = 1e-4  # labels below this are left out of the map (the contract: "non-negligible mass")


class Snapshotting(Protocol):
    """What publishes a :class:`MapSnapshot` (the mapper)."""

    def snapshot(self) -> MapSnapshot: ...


MapSource = MapSnapshot | Snapshotting


def as_snapshot(source: MapSource) -> MapSnapshot:
    """``source`` itself when it is a snapshot, else its current ``snapshot()``."""
    return source if isinstance(source, MapSnapshot) else source.snapshot()


def _distribution(names: tuple[str, ...], probs: FloatArray, *, min_mass: float = 0.0) -> dict[str, float]:
    keep = {n: float(p) for n, p in zip(names, probs) if p >= min_mass}
    total = sum(keep.values())
    return {n: v / total for n, v in keep.items()}


def _particle(snap: MapSnapshot, particle: int | None) -> ParticleSnapshot:
    return snap.ml if particle is None else snap.particles[particle]


def semantic_map(source: MapSource, *, input_digest: str, among: Sequence[int] | None = None) -> SemanticMap:
    """The ML particle's semantic graph as the contract's document. With ``among`` (positions in the particle list:
    a hypothesis's particles, :mod:`mapping.uncertainty`), the document of the ML particle among them, listing only
    them, with their weights normalised among them (``provenance.particles`` counts them)."""
    snap = as_snapshot(source)
    chosen = list(snap.particles) if among is None else [snap.particles[i] for i in among]
    ml = snap.ml if among is None else max(chosen, key=lambda p: (p.log_weight, -p.id))
    nodes = [
        MapNode(id=n.id, t=n.t, pose=tuple(float(v) for v in ml.poses[n.id]), region=ml.region_of[n.id])
        for n in snap.nodes
    ]
    regions = [
        MapRegion(
            id=r.id,
            nodes=list(r.nodes),
            category=_distribution(ml.categories, r.category),
            labels=_distribution(ml.labels, r.labels, min_mass=_MIN_LABEL_MASS),
        )
        for r in ml.regions
    ]
    weight = {p.id: p.weight for p in chosen}
    if among is not None:  # conditioned on the hypothesis
        total = sum(weight.values())
        weight = {k: (v / total if total > 0 else 1.0 / len(weight)) for k, v in weight.items()}
    ordered = sorted(chosen, key=lambda p: (p is not ml, p.id))
    particles = [
        ParticleSummary(id=p.id, weight=weight[p.id], log_weight=p.log_weight, regions=len(p.regions)) for p in ordered
    ]
    cfg = snap.config
    return SemanticMap(
        provenance=Provenance(
            version=mapping.__version__,
            seed=cfg.particles.seed,
            particles=cfg.particles.count if among is None else len(chosen),
            # semantics.image_dir is where this run found its frames (a blob or temporary folder), not a parameter.
            config=cfg.model_dump(mode="json", exclude={"simulation": True, "urban": True, "evaluation": True,
                                                        "occupancy": True, "semantics": {"image_dir"}}),
            input=input_digest,
        ),
        nodes=nodes,
        regions=regions,
        region_edges=list(ml.region_edges),
        particles=particles,
        # extension: the ML particle's candidate regions (language.candidate_regions), none for another particle
        candidate_regions=[
            MapCandidateRegion(centroid=b.region.centroid, area=b.region.area, extent=b.region.extent,
                               category=_distribution(ml.categories, b.category),
                               labels=_distribution(ml.labels, b.label, min_mass=_MIN_LABEL_MASS))
            for b in (snap.candidates if ml is snap.ml else ())
        ],
    )


def trajectory(source: MapSource, particle: int | None = None) -> Trajectory:
    """A corrected pose for every scan: its node's optimised pose ⊕ the scan's registration to the node's scan.

    Where registration failed the odometry between node and scan is used instead
    (``snapshot.scans.poses().registered`` says which). At a node's own scan the pose equals the node's pose.
    ``particle``: an index (None = ML).

    With ``evaluation.trajectory_frame = "laser"`` every pose is moved on by the laser mounting (each scan by its
    node's ``ScanEvent.laser_pose``: one laser, mounted once, so the scans between two nodes share it): the frame of
    the Radish corrected logs' FLASER poses, which FR079's relations are in (docs/metrics.md). On a log
    whose laser sits at the base the two frames are one.
    """
    snap = as_snapshot(source)
    scans = snap.scans.poses()
    if not len(scans.t):
        return Trajectory(t=np.zeros(0), poses=np.zeros((0, 3)))
    node_pose = _particle(snap, particle).poses[scans.node]
    poses = compose(node_pose, scans.relative)
    if snap.config.evaluation.trajectory_frame == "laser":
        mount = np.array([n.scan.laser_pose for n in snap.nodes], dtype=float).reshape(-1, 3)
        if mount.any():
            poses = compose(poses, mount[scans.node])
    t = np.array(scans.t)
    # Equal stamps keep input order; a stable sort keeps TUM non-decreasing.
    order = np.argsort(t, kind="stable")
    return Trajectory(t=t[order], poses=poses[order])


def returned_beams(scan: ScanEvent) -> NDArray[np.bool_]:
    """Beams of ``scan`` that hit something: a valid range strictly below ``range_max`` (a reading of exactly
    ``range_max`` is how many drivers write "nothing within range")."""
    return scan.valid_mask() & (scan.ranges < scan.range_max)


def occupancy_grid(
    source: MapSource,
    *,
    resolution: float = 0.05,
    particle: int | None = None,
    no_return_clear_m: float | None = None,
) -> tuple[NDArray[np.uint8], FloatArray]:
    """An occupancy image (0 occupied, 254 free, 205 unknown; row 0 at the top) and its lower-left origin.

    Built from the node scans at the particle's poses: free cells along each returned beam from the laser,
    occupied at its end. A beam without a return (:func:`returned_beams`) clears only its first
    ``no_return_clear_m`` metres (default ``config.occupancy.no_return_clear_m``; 0 = none) and marks nothing
    occupied, so the grid's extent is that of the returns, not of the sensor's reach. ``particle``: an index
    (None = ML).
    """
    snap = as_snapshot(source)
    poses = _particle(snap, particle).poses
    clear = snap.config.occupancy.no_return_clear_m if no_return_clear_m is None else no_return_clear_m
    starts, ends, hits = [], [], []
    for n in snap.nodes:
        scan = n.scan
        laser = compose(poses[n.id], np.asarray(scan.laser_pose, dtype=float))
        hit = returned_beams(scan)
        reach = np.where(hit, scan.ranges, min(clear, scan.range_max))
        keep = hit | (reach > 0.0)
        if not keep.any():
            continue
        a = laser[2] + scan.angles()[keep]
        r = reach[keep]
        ends.append(laser[:2] + np.column_stack([r * np.cos(a), r * np.sin(a)]))
        starts.append(np.repeat(laser[None, :2], len(r), axis=0))
        hits.append(hit[keep])
    if not ends:
        return np.full((1, 1), 205, np.uint8), np.zeros(3)
    e = np.vstack(ends)
    s = np.vstack(starts)
    is_hit = np.concatenate(hits)
    lo = np.minimum(e.min(axis=0), s.min(axis=0)) - 1.0
    hi = np.maximum(e.max(axis=0), s.max(axis=0)) + 1.0
    w, h = (np.ceil((hi - lo) / resolution).astype(int) + 1).tolist()
    free = np.zeros((h, w), np.int32)
    hit = np.zeros((h, w), np.int32)
    # Sample every beam at half-cell steps (vectorised per step count bucket).
    length = np.hypot(*(e - s).T)
    steps = np.maximum((length / (0.5 * resolution)).astype(int), 1)
    for k in np.unique(np.minimum(steps, 2000)):
        sel = np.minimum(steps, 2000) == k
        frac = np.arange(k)[None, :, None] / k
        pts = s[sel, None, :] + frac * (e[sel] - s[sel])[:, None, :]
        cells = np.floor((pts.reshape(-1, 2) - lo) / resolution).astype(int)
        np.add.at(free, (cells[:, 1], cells[:, 0]), 1)
    cells = np.floor((e[is_hit] - lo) / resolution).astype(int)
    np.add.at(hit, (cells[:, 1], cells[:, 0]), 1)
    img = np.full((h, w), 205, np.uint8)
    img[free > 0] = 254
    img[hit >= np.maximum(1, free // 4)] = 0
    return img[::-1].copy(), np.array([lo[0], lo[1], 0.0])


def write_grid(prefix: str | Path, image: NDArray[np.uint8], origin: FloatArray, *, resolution: float = 0.05) -> Path:
    """PGM + YAML in the nav2 map_server convention (origin = lower-left pixel, image row 0 = top)."""
    from mapping.export.occupancy import map_yaml, pgm_bytes

    prefix = Path(prefix)
    pgm = prefix.with_suffix(".pgm")
    pgm.write_bytes(pgm_bytes(image))
    yaml = prefix.with_suffix(".yaml")
    yaml.write_text(map_yaml(pgm.name, origin, resolution))
    return yaml
