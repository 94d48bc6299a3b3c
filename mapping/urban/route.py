"""Reader and validator of an urban route folder (spec/urban-route.md): frames.jsonl, classes.json, truth.jsonl.

Every bad record raises :class:`~mapping.errors.InputError` naming ``file:line: field``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mapping.errors import InputError, InputErrors
from mapping.urban.classes import ClassTable, load_class_table

_IMAGE_KEYS = ("labels", "disparity", "depth", "left", "right")


class Camera(BaseModel):
    """Pinhole intrinsics in pixels; ``baseline`` in metres (needed with disparity)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    fx: float = Field(gt=0.0)
    fy: float = Field(gt=0.0)
    cx: float
    cy: float
    baseline: float | None = Field(None, gt=0.0)


class FrameRecord(BaseModel):
    """One line of frames.jsonl."""

    model_config = ConfigDict(extra="allow", frozen=True)
    frame: str = Field(min_length=1)
    t: float
    pose: tuple[float, float, float, float] | None = None
    gnss: tuple[float, float, float] | None = None
    camera: Camera | None = None
    camera_pose: tuple[float, float, float, float] | None = None
    labels: str | None = None
    disparity: str | None = None
    depth: str | None = None
    left: str | None = None
    right: str | None = None


@dataclass(frozen=True)
class Frame:
    """A validated frame: absolute image paths, the camera in force and a local metric pose."""

    name: str
    t: float
    line: int
    pose: np.ndarray  # (4,) x, y, z, yaw in the route's local frame
    camera: Camera | None
    camera_pose: np.ndarray  # (4,) camera in the vehicle frame
    labels: Path | None = None
    disparity: Path | None = None
    depth: Path | None = None
    left: Path | None = None
    right: Path | None = None


@dataclass
class Route:
    """A drive: frames in time order, its class table, optional truth areas and GNSS origin."""

    root: Path
    frames: list[Frame]
    classes: ClassTable
    truth: dict[str, int] | None = None
    gnss_origin: tuple[float, float, float] | None = None
    extras: dict[str, object] = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        return [f.name for f in self.frames]


# WGS-84 ellipsoid, for the GNSS -> local east-north-up conversion the contract asks of readers.
_A = 6378137.0
_E2 = 6.69437999014e-3


def _ecef(lat: float, lon: float, alt: float) -> np.ndarray:
    la, lo = math.radians(lat), math.radians(lon)
    n = _A / math.sqrt(1.0 - _E2 * math.sin(la) ** 2)
    return np.array(
        [(n + alt) * math.cos(la) * math.cos(lo), (n + alt) * math.cos(la) * math.sin(lo),
         (n * (1.0 - _E2) + alt) * math.sin(la)]
    )  # fmt: skip


def gnss_to_enu(gnss: np.ndarray, origin: tuple[float, float, float]) -> np.ndarray:
    """(N, 3) lat, lon, alt -> (N, 3) east, north, up metres at ``origin`` (exact ECEF rotation)."""
    lat0, lon0 = math.radians(origin[0]), math.radians(origin[1])
    o = _ecef(*origin)
    rot = np.array(
        [[-math.sin(lon0), math.cos(lon0), 0.0],
         [-math.sin(lat0) * math.cos(lon0), -math.sin(lat0) * math.sin(lon0), math.cos(lat0)],
         [math.cos(lat0) * math.cos(lon0), math.cos(lat0) * math.sin(lon0), math.sin(lat0)]]
    )  # fmt: skip
    return np.array([rot @ (_ecef(*g) - o) for g in np.asarray(gnss, float)]).reshape(-1, 3)


def enu_to_gnss(enu: np.ndarray, origin: tuple[float, float, float]) -> np.ndarray:
    """Inverse of :func:`gnss_to_enu` to ~1e-9 deg: small-area tangent-plane inversion refined twice."""
    enu = np.asarray(enu, float).reshape(-1, 3)
    lat0 = math.radians(origin[0])
    m_per_deg_lat = math.pi * _A * (1 - _E2) / (180.0 * (1 - _E2 * math.sin(lat0) ** 2) ** 1.5)
    m_per_deg_lon = math.pi * _A * math.cos(lat0) / (180.0 * math.sqrt(1 - _E2 * math.sin(lat0) ** 2))
    guess = np.column_stack(
        [origin[0] + enu[:, 1] / m_per_deg_lat, origin[1] + enu[:, 0] / m_per_deg_lon, origin[2] + enu[:, 2]]
    )
    for _ in range(2):  # Newton-like refinement with the diagonal Jacobian
        err = gnss_to_enu(guess, origin) - enu
        guess = guess - np.column_stack([err[:, 1] / m_per_deg_lat, err[:, 0] / m_per_deg_lon, err[:, 2]])
    return guess


_LAYOUTS = {"pose": "[x, y, z, yaw]", "camera_pose": "[x, y, z, yaw]", "gnss": "[lat, lon, alt]"}


def _field_of(exc: ValidationError) -> tuple[str, str]:
    err = exc.errors()[0]
    loc = err["loc"]
    if loc and loc[0] in _LAYOUTS:  # "pose.3: Field required" says less than the expected layout
        return str(loc[0]), f"expected {_LAYOUTS[str(loc[0])]} as numbers ({err['msg']})"
    return ".".join(str(p) for p in loc) or "record", err["msg"]


def read_frames(root: Path, *, check_files: bool = True) -> tuple[list[Frame], tuple[float, float, float] | None]:
    """Parse and validate ``root/frames.jsonl``; all bad records are reported together."""
    path = root / "frames.jsonl"
    if not path.is_file():
        raise InputError(path, 0, "frames.jsonl", "file not found")
    errors: list[InputError] = []
    records: list[tuple[int, FrameRecord]] = []
    for no, raw in enumerate(path.read_text().splitlines(), start=1):
        if not raw.strip():
            continue
        try:
            obj = json.loads(raw)
        except json.JSONDecodeError as exc:
            errors.append(InputError(path, no, "json", exc.msg))
            continue
        if not isinstance(obj, dict):
            errors.append(InputError(path, no, "record", "expected a JSON object"))
            continue
        try:
            records.append((no, FrameRecord.model_validate(obj)))
        except ValidationError as exc:
            errors.append(InputError(path, no, *_field_of(exc)))
    if not records and not errors:
        errors.append(InputError(path, 0, "frames.jsonl", "no frames"))
    frames: list[Frame] = []
    seen: set[str] = set()
    camera: Camera | None = None
    last_t = -math.inf
    origin = next((r.gnss for _, r in records if r.gnss is not None), None)
    for no, rec in records:
        if rec.frame in seen:
            errors.append(InputError(path, no, "frame", f"frame {rec.frame!r} repeats"))
        seen.add(rec.frame)
        if rec.t < last_t:
            errors.append(InputError(path, no, "t", f"time goes back ({rec.t} < {last_t})"))
        last_t = max(last_t, rec.t)
        camera = rec.camera or camera  # the camera of the first line holds until a line gives another
        if rec.labels is None:
            errors.append(InputError(path, no, "labels", "missing: every frame needs a label image"))
        if (rec.disparity or rec.right) and (camera is None or camera.baseline is None):
            errors.append(InputError(path, no, "camera", "disparity or stereo needs a camera with a baseline"))
        if rec.depth and camera is None:
            errors.append(InputError(path, no, "camera", "depth needs camera intrinsics"))
        # "left" alone is a monocular RGB frame (the BoW baselines use it); "right" needs its left image.
        if rec.right and not rec.left:
            errors.append(InputError(path, no, "left", "a right image needs its left image"))
        if rec.pose is not None and rec.gnss is not None:
            errors.append(InputError(path, no, "gnss", "give pose or gnss, not both"))
        files: dict[str, Path | None] = {}
        for key in _IMAGE_KEYS:
            rel = getattr(rec, key)
            files[key] = None if rel is None else (root / rel)
            if check_files and rel is not None and not (root / rel).is_file():
                errors.append(InputError(path, no, key, f"file not found: {rel}"))
        if rec.pose is not None:
            pose = np.asarray(rec.pose, float)
        elif rec.gnss is not None and origin is not None:
            enu = gnss_to_enu(np.asarray([rec.gnss]), origin)[0]
            pose = np.array([enu[0], enu[1], enu[2], math.nan])  # heading filled from the track below
        else:
            pose = np.full(4, math.nan)
        cam_pose = np.zeros(4) if rec.camera_pose is None else np.asarray(rec.camera_pose, float)
        frames.append(Frame(rec.frame, rec.t, no, pose, camera, cam_pose, **files))
    if errors:
        raise errors[0] if len(errors) == 1 else InputErrors(errors)
    _fill_gnss_headings(frames)
    return frames, origin


def _fill_gnss_headings(frames: list[Frame]) -> None:
    """GNSS gives no yaw: take the direction of travel to the next distinct position."""
    xy = np.array([f.pose[:2] for f in frames])
    for i, f in enumerate(frames):
        if not math.isnan(f.pose[3]) or math.isnan(f.pose[0]):
            continue
        j = i + 1
        while j < len(frames) and np.allclose(xy[j], xy[i]):
            j += 1
        d = xy[j] - xy[i] if j < len(frames) else xy[i] - xy[max(i - 1, 0)]
        f.pose[3] = math.atan2(d[1], d[0]) if np.any(d) else 0.0


def read_truth(path: Path, names: set[str]) -> dict[str, int]:
    """``truth.jsonl``: ``{"frame": "000123", "area": 2}`` per line, frames known to the route."""
    truth: dict[str, int] = {}
    for no, raw in enumerate(path.read_text().splitlines(), start=1):
        if not raw.strip():
            continue
        try:
            obj = json.loads(raw)
        except json.JSONDecodeError as exc:
            raise InputError(path, no, "json", exc.msg) from None
        if not isinstance(obj, dict):
            raise InputError(path, no, "record", "expected a JSON object")
        name, area = obj.get("frame"), obj.get("area")
        if not isinstance(name, str) or name not in names:
            raise InputError(path, no, "frame", f"unknown frame {name!r}")
        if not isinstance(area, int) or isinstance(area, bool):
            raise InputError(path, no, "area", f"expected an integer area, got {area!r}")
        truth[name] = area
    return truth


def read_route(root: str | Path, *, check_files: bool = True) -> Route:
    """Read a route folder: frames (validated), class table (default or classes.json), truth if present."""
    root = Path(root)
    frames, origin = read_frames(root, check_files=check_files)
    classes_path = root / "classes.json"
    classes = load_class_table(classes_path) if classes_path.is_file() else ClassTable()
    truth_path = root / "truth.jsonl"
    truth = read_truth(truth_path, {f.name for f in frames}) if truth_path.is_file() else None
    return Route(root=root, frames=frames, classes=classes, truth=truth, gnss_origin=origin)
