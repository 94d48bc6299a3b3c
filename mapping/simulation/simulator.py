"""``simulate_tour``: a narrated guided tour of a floor plan, as tour-log events plus ground truth.

Steps: plan the route (:mod:`tour_plan`), drive it (:mod:`trajectory`), then sample the sensors on
fixed clocks — odometry with drift, laser scans by ray casting the true pose, the two appearance
classifiers — and let the guide speak (:mod:`narration`). Each part draws from its own child of the
given generator, so changing one part's parameters leaves the others' random draws unchanged.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from mapping.config import SimulationConfig
from mapping.events import AnyEvent, AppearanceEvent, ImageEvent, OdometryEvent, ScanEvent, UtteranceEvent
from mapping.geometry import between
from mapping.io.tour_writer import write_tour
from mapping.io.truth import TruthRecord
from mapping.simulation.appearance import classifier_output
from mapping.simulation.camera import CameraRenderer
from mapping.simulation.floor_plan import FloorPlan, load_vocabulary
from mapping.simulation.narration import NarrationTruth, choose_labels, narrate
from mapping.simulation.raycast import cast_rays
from mapping.simulation.tour_plan import TourPlan, plan_tour
from mapping.simulation.trajectory import Trajectory, drive, simulate_odometry

#: Order of events that share a time stamp: the pose first, then what was sensed there.
_TYPE_ORDER = {"odometry": 0, "scan": 1, "image": 2, "appearance": 3, "utterance": 4}


@dataclass(frozen=True, eq=False)
class Tour:
    """A simulated tour: events (tour-log contract), truth, narration truth, and what produced them."""

    floor: FloorPlan
    plan: TourPlan
    trajectory: Trajectory
    events: list[AnyEvent]
    truth: list[TruthRecord]
    narration: list[NarrationTruth]
    labels: list[str]
    #: Map-frame pose of the truth frame's origin (the robot's true start pose).
    start_pose: NDArray[np.float64]
    #: Camera frames by the ``file`` their image events name (``images/NNNNNN.png``), when rendered.
    images: dict[str, NDArray[np.uint8]] = field(default_factory=dict)

    @property
    def length(self) -> float:
        return self.plan.length

    @property
    def duration(self) -> float:
        return self.trajectory.duration

    def write(self, folder: str | Path) -> Path:
        """Write ``tour.jsonl``, ``truth.jsonl``, ``narration_truth.jsonl``, ``floor.json``/``.png``, ``rooms.png``
        and the camera frames (``images/``)."""
        out = write_tour(folder, self.events, truth=self.truth)
        for name, frame in self.images.items():
            (out / name).parent.mkdir(parents=True, exist_ok=True)
            Image.fromarray(frame).save(out / name)
        with (out / "narration_truth.jsonl").open("w") as fh:
            for n in self.narration:
                fh.write(json.dumps(n.model_dump(mode="json"), separators=(",", ":")) + "\n")
        (out / "floor.json").write_text(json.dumps(self.floor_record(), indent=1) + "\n")
        Image.fromarray(np.where(self.floor.occupied, 0, 255).astype(np.uint8)).save(out / "floor.png")
        Image.fromarray((self.floor.room_index + 1).astype(np.uint16)).save(out / "rooms.png")
        return out

    def floor_record(self) -> dict[str, object]:
        f = self.floor
        return {
            "schema": "semmap.simulated-floor/1",
            "name": f.name,
            "meta": f.meta,
            "resolution": f.resolution,
            "size_px": [f.shape[1], f.shape[0]],
            "map_frame": "x right, y up, origin at the bottom-left corner of floor.png",
            "truth_frame_in_map": [round(float(v), 6) for v in self.start_pose],
            "rooms": [
                {"id": r.id, "category": r.category, "appearance": r.appearance, "label": self.labels[r.index],
                 "area": round(r.area, 3), "centroid": [round(r.centroid[0], 3), round(r.centroid[1], 3)]}
                for r in f.rooms
            ],
            "tour": {"length_m": round(self.length, 3), "duration_s": round(self.duration, 3),
                     "visits": [f.rooms[i].id for i in self.plan.visits], "start": f.rooms[self.plan.start_room].id},
        }


def _ticks(duration: float, rate: float) -> NDArray[np.float64]:
    n = int(math.floor(duration * rate + 1e-9)) + 1
    return np.round(np.arange(n) / rate, 6)


def simulate_scans(
    floor: FloorPlan, poses: NDArray[np.float64], *, config: SimulationConfig, rng: np.random.Generator
) -> NDArray[np.float64]:
    """Ranges ``(N, beams)`` at true poses: exact ray cast, Gaussian noise, dropouts and misses as ``inf``."""
    half = math.radians(config.fov_deg) / 2.0
    beams = -half + np.arange(config.beams) * (2.0 * half / (config.beams - 1))
    angles = (poses[:, 2:3] + beams[None, :]).ravel()
    origins = np.repeat(poses[:, :2], config.beams, axis=0)
    r = cast_rays(floor.obstacles, floor.resolution, origins, angles, max_range=config.range_max)
    r = r.reshape(len(poses), config.beams)
    r = r + config.range_noise_std * rng.standard_normal(r.shape)
    r[rng.random(r.shape) < config.dropout_rate] = np.inf
    r[(r < config.range_min) | (r > config.range_max)] = np.inf
    return np.where(np.isfinite(r), np.round(r, 4), np.inf)


def simulate_tour(floor: FloorPlan, *, config: SimulationConfig, rng: np.random.Generator) -> Tour:
    """A narrated tour of ``floor`` (same floor, config and seed → identical events)."""
    # The first six as before images, the first seven as before pauses (spawned children do not depend on how many).
    r_plan, r_odom, r_scan, r_app, r_lab, r_talk, r_cam, r_pause = rng.spawn(8)
    # 1. Route and true motion.
    plan = plan_tour(floor, config=config, rng=r_plan)
    traj = drive(plan, config=config, rng=r_pause)
    start = traj.at([0.0])[0]
    # 2. Odometry with drift.
    t_odom = _ticks(traj.duration, config.odom_rate_hz)
    odom = simulate_odometry(traj.at(t_odom), config=config, rng=r_odom)
    events: list[AnyEvent] = [
        OdometryEvent(t=float(t), x=round(float(p[0]), 6), y=round(float(p[1]), 6), theta=round(float(p[2]), 6))
        for t, p in zip(t_odom, odom)
    ]
    # 3. Laser scans and truth at the scan clock.
    t_scan = _ticks(traj.duration, config.scan_rate_hz)
    scan_poses = traj.at(t_scan)
    ranges = simulate_scans(floor, scan_poses, config=config, rng=r_scan)
    half = math.radians(config.fov_deg) / 2.0
    inc = 2.0 * half / (config.beams - 1)
    for t, rr in zip(t_scan, ranges):
        events.append(ScanEvent(t=float(t), angle_min=-half, angle_increment=inc, angle_max=half,
                                range_min=config.range_min, range_max=config.range_max, ranges=rr))
    labels = choose_labels(floor, load_vocabulary(), r_lab)
    region = floor.region_at(scan_poses[:, :2])
    rel = between(start, scan_poses)
    truth = []
    for t, p, k in zip(t_scan, rel, region):
        room = floor.rooms[int(k)] if k >= 0 else None
        truth.append(TruthRecord(
            t=float(t), x=round(float(p[0]), 6), y=round(float(p[1]), 6), theta=round(float(p[2]), 6),
            region=room.id if room else "none", category=room.category if room else "none",
            label=labels[room.index] if room else "none",
        ))
    # 4. Appearance classifiers (laser, camera) on their own clock.
    if config.appearance_rate_hz > 0:
        t_app = _ticks(traj.duration, config.appearance_rate_hz)
        app_region = floor.region_at(traj.at(t_app)[:, :2])
        for t, k in zip(t_app, app_region):
            if k < 0:
                continue
            true_class = floor.rooms[int(k)].appearance
            for source, acc in (("laser", config.laser_classifier_accuracy),
                                ("camera", config.camera_classifier_accuracy)):
                probs = classifier_output(true_class, accuracy=acc, rng=r_app)
                events.append(AppearanceEvent(t=float(t), source=source, probs=probs))  # type: ignore[arg-type]
    # 5. Camera frames (rendered from the floor plan; the mapper's camera classifier reads them).
    images: dict[str, NDArray[np.uint8]] = {}
    if config.images:
        renderer = CameraRenderer(floor)
        t_img = _ticks(traj.duration, config.image_rate_hz)
        for k, (t, pose) in enumerate(zip(t_img, traj.at(t_img))):
            name = f"images/{k:06d}.png"
            images[name] = renderer.render(pose, r_cam)
            events.append(ImageEvent(t=float(t), file=name))
    # 6. The guide's narration.
    narration = narrate(floor, traj, labels, config=config, rng=r_talk)
    events += [UtteranceEvent(t=n.t, text=n.text) for n in narration]
    events.sort(key=lambda e: (e.t, _TYPE_ORDER[e.type]))
    return Tour(floor, plan, traj, events, truth, narration, labels, start, images)


def floor_from_spec(spec: str, *, seed: int = 0, data_dir: str | Path | None = None) -> FloorPlan:
    """``generated`` (seeded), ``ipa:NAME`` (a real ipa_room_segmentation map) or ``ipa:NAME+furniture`` (the same
    rooms, with the laser and the planner seeing ``NAME_furnitures.png``)."""
    from mapping.simulation.generated_floor import generated_floor
    from mapping.simulation.ipa_floor import IPA_MAPS, ipa_floor

    if spec == "generated":
        return generated_floor(seed=seed)
    if spec.startswith("ipa:"):
        name, plus, extra = spec[4:].partition("+")
        if name not in IPA_MAPS:
            raise ValueError(f"unknown ipa map {name!r}; one of {', '.join(IPA_MAPS)}")
        if plus and extra != "furniture":
            raise ValueError(f"--floor ipa:{name}+{extra}: the only suffix is '+furniture'")
        return ipa_floor(name, data_dir=data_dir, furniture=bool(plus))
    raise ValueError(f"--floor must be 'generated', 'ipa:NAME' or 'ipa:NAME+furniture', got {spec!r}")
