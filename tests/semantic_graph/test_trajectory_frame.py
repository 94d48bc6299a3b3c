"""The per-scan trajectory in the laser frame (``evaluation.trajectory_frame = "laser"``): a robot whose laser sits
0.3 m ahead of its base drives out through a door and back; relations made from the true *laser* poses (as the
Freiburg relations are, from the corrected logs' FLASER poses) between the way out and the way back, half a turn
apart, are off by twice the mounting in the base frame and scored right in the laser frame."""

from __future__ import annotations

import numpy as np
from two_room_world import drive, two_rooms

from mapping.config import EvaluationConfig, ParticleConfig, SemmapConfig
from mapping.evaluation.relations import Relations, relations_error
from mapping.events import OdometryEvent, ScanEvent
from mapping.geometry import between, compose, inverse
from mapping.map_export import trajectory
from mapping.semantic_graph import SemanticGraphMapper

_MOUNT = np.array([0.3, 0.0, 0.0])  # the laser in the base frame
_PATH = [(1.5, 2.0), (4, 3), (5.5, 3), (8, 3), (10.5, 3.0), (8, 3), (5.5, 3), (4, 3), (1.5, 2.0)]


def _events():  # type: ignore[no-untyped-def]
    """drive()'s poses taken as the laser's (its rays are cast from them); the wheels report the base's."""
    occ, _ = two_rooms()
    events, _, truth = drive(occ, _PATH)
    out = []
    for ev in events:
        if isinstance(ev, OdometryEvent):
            base = compose(ev.pose, inverse(_MOUNT))
            out.append(OdometryEvent(t=ev.t, x=float(base[0]), y=float(base[1]), theta=float(base[2])))
        else:
            assert isinstance(ev, ScanEvent)
            out.append(ev.model_copy(update={"laser_pose": tuple(float(v) for v in _MOUNT)}))
    return out, truth


def _map(events, frame: str) -> SemanticGraphMapper:  # type: ignore[no-untyped-def]
    mapper = SemanticGraphMapper(SemmapConfig(particles=ParticleConfig(count=2, seed=0),
                                              evaluation=EvaluationConfig(trajectory_frame=frame)))  # fmt: skip
    for ev in events:
        mapper.push(ev)
    mapper.finish()
    return mapper


def test_relations_between_the_laser_poses_are_scored_in_the_laser_frame() -> None:
    events, truth = _events()
    stamps = np.array([ev.t for ev in events if isinstance(ev, ScanEvent)])
    half = len(truth) // 2
    out = np.arange(10, half - 10, 5)  # the way out; each joined to the scan at the same place on the way back
    back = np.array([len(truth) - 1 - k for k in out])
    rel = Relations(t1=stamps[out], t2=stamps[back], delta=between(truth[out], truth[back]))
    assert np.all(np.abs(np.abs(rel.delta[:, 2]) - np.pi) < 0.2)  # half a turn apart
    base, laser = _map(events, "base"), _map(events, "laser")
    assert np.array_equal(base.ml_particle().est, laser.ml_particle().est)  # an output only: the same map
    err_base = relations_error(trajectory(base), rel).translation_m.mean
    err_laser = relations_error(trajectory(laser), rel).translation_m.mean
    assert err_base > 0.4  # twice the mounting (0.6 m) off
    assert err_laser < 0.1
