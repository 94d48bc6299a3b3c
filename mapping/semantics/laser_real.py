"""Real labelled laser scans: a Radish corrected log registered to the ipa plan of its building.

Each scan of the log (poses = the log's SLAM-corrected FLASER poses) takes the appearance class of the plan
room under its registered pose (:func:`mapping.evaluation.plan_registration.plan_truth`; room appearance by the
simulator's rule, the same as the simulated sets). The registration — a :class:`RealLogTruth` per log — is the
output of ``python -m benchmarks.mapping.radish_registration`` (``benchmarks/results/radish_registration.json``).

:func:`plan_cast_scans` casts the same scans in the plan instead (same poses, beam angles and range): the
difference between a model's accuracy on the two separates what the real sensor and clutter change from what
the building's geometry itself asks of the model.

The Intel lab log is an independent check of the project's figures (issue #19): nothing is fit on it, and
:func:`read_registration` refuses it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError

from mapping.errors import InputError
from mapping.evaluation.plan_registration import PlanTransform, plan_truth
from mapping.io.carmen import read_carmen
from mapping.odometry import posed_scans
from mapping.semantics.laser_features import scan_features
from mapping.simulation.ipa_floor import ipa_floor
from mapping.simulation.raycast import cast_rays

#: Logs no model may be fit on (the issue's independent check).
NOT_FOR_TRAINING: tuple[str, ...] = ("intel",)


class PlanTransformModel(BaseModel):
    model_config = ConfigDict(extra="ignore")

    theta: float
    tx: float
    ty: float
    resolution: float
    mirrored: bool = False


class RealLogTruth(BaseModel):
    """One registered log: its name (``radish_corrected_logs/<log>-corrected.log.gz``), plan and transform."""

    model_config = ConfigDict(extra="ignore")

    log: str
    plan: str
    transform: PlanTransformModel


def read_registration(path: str | Path, logs: list[str] | None = None) -> list[RealLogTruth]:
    """The registered logs of a registration results file (``logs``: only these, in this order)."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(p, 0, "", f"cannot read registration: {exc}") from None
    rows = doc.get("results", doc) if isinstance(doc, dict) else doc
    if not isinstance(rows, list):
        raise InputError(p, 0, "results", "expected a list of registered logs")
    try:
        found = {r.log: r for r in (RealLogTruth.model_validate(row) for row in rows)}
    except ValidationError as exc:
        raise InputError(p, 0, "results", f"not a registration row: {exc.errors()[0]['msg']}") from None
    wanted = list(found) if logs is None else logs
    for name in wanted:
        if name.startswith(NOT_FOR_TRAINING):
            raise InputError(p, 0, "log", f"{name}: kept as an independent check, not for training")
        if name not in found:
            raise InputError(p, 0, "log", f"{name}: not in the registration file (has {sorted(found)})")
    return [found[n] for n in wanted]


def real_labelled_scans(
    data_dir: str | Path, truth: RealLogTruth, *, plan_cast: bool = False, filled: bool = False
) -> tuple[np.ndarray, list[str], list[str]]:
    """Features ``(N, F)`` (the plain ones; :data:`~mapping.semantics.laser_features.ALL_NAMES` with ``filled``),
    appearance classes and room categories of every scan of a registered log; with ``plan_cast`` the features of
    the scans :func:`plan_cast_scans` casts in the plan instead."""
    path = Path(data_dir) / "radish_corrected_logs" / f"{truth.log}-corrected.log.gz"
    if not path.is_file():
        raise InputError(path, 0, "", "log not found")
    scans = list(posed_scans(read_carmen(path, pose_source="flaser")))
    t = truth.transform
    tr = PlanTransform(theta=t.theta, tx=t.tx, ty=t.ty, resolution=t.resolution, mirrored=t.mirrored)
    floor = ipa_floor(truth.plan, data_dir=data_dir, resolution=tr.resolution)
    records = plan_truth(scans, floor, tr)
    rooms = {r.id: r for r in floor.rooms}
    if plan_cast:
        poses = tr.poses(np.array([p for _, p in scans]))
        x = np.array([scan_features(plan_cast_scans(floor.occupied, floor.resolution, pose, s.angles(), s.range_max),
                                    s.angles(), range_max=s.range_max, filled=filled)
                      for (s, _), pose in zip(scans, poses)])
    else:
        x = np.array([scan_features(s.ranges, s.angles(), range_max=s.range_max, filled=filled) for s, _ in scans])
    return x, [rooms[r.region].appearance for r in records], [r.category for r in records]


def plan_cast_scans(
    occupied: np.ndarray, resolution: float, pose: np.ndarray, angles: np.ndarray, range_max: float
) -> np.ndarray:
    """Ranges of beams ``angles`` (laser frame) cast in the plan ``occupied`` from ``pose`` (plan metres, x y θ)."""
    xy = np.repeat(np.asarray(pose[:2], dtype=float)[None, :], angles.size, axis=0)
    return cast_rays(occupied, resolution, xy, float(pose[2]) + angles, max_range=range_max)
