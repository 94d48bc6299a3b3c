"""The simulated guide's typed narration: egocentric and allocentric utterances that are true when said.

Moments to speak: 1 s into the tour, every stop at a visited room (mid-dwell) and, in each hallway
stretch longer than 4 m, the point 40 % along it. At each moment the guide speaks with probability
``narration_per_room``. At a room the utterance is allocentric with probability
``allocentric_fraction`` (when some relation holds), else egocentric about the room the robot stands
in; in a hallway it is allocentric whenever a relation holds (guides rarely name hallways, §V-D). Allocentric facts come from
:mod:`mapping.simulation.relations`, whose docstring holds the truth rule of every relation.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict

from mapping.config import SimulationConfig
from mapping.simulation.floor_plan import FloorPlan
from mapping.simulation.relations import ROBOT_FRAME, Fact, RegionGeometry
from mapping.simulation.trajectory import Trajectory

EGOCENTRIC = (
    "this is the {r}",
    "we are in the {r}",
    "I'm at the {r}",
    "here is the {r}",
    "welcome to the {r}",
    "you are now in the {r}",
    "we are standing in the {r}",
)
EGOCENTRIC_ROOM_ONLY = ("this room is the {r}",)
ALLOCENTRIC: dict[str, tuple[str, ...]] = {
    "next_to": ("the {r} is next to the {l}", "the {r} is beside the {l}"),
    "near": ("the {r} is near the {l}", "the {r} is close to the {l}"),
    "down": ("the {r} is down the {l}", "the {r} is further down the {l}"),
    "at_end_of": ("the {r} is at the end of the {l}",),
    "across_from": ("the {r} is across from the {l}", "the {r} is opposite the {l}"),
    "past": ("the {r} is past the {l}", "the {r} is just past the {l}"),
    "between": ("the {r} is between the {l} and the {m}",),
    "in_front_of": ("the {r} is in front of us", "the {r} is ahead of us"),
    "behind": ("the {r} is behind us", "the {r} is behind you"),
    "left_of": ("the {r} is on the left", "the {r} is to our left"),
    "right_of": ("the {r} is on the right", "the {r} is to our right"),
}
#: Hallway stretches shorter than this (m) get no narration moment.
_HALL_STRETCH = 4.0
#: The guide talks about regions whose centroid is within this distance (m) of the robot.
_TALK_RADIUS = 15.0


class NarrationTruth(BaseModel):
    """One line of ``narration_truth.jsonl`` (an extension of the tour-log contract)."""

    model_config = ConfigDict(frozen=True)

    t: float
    text: str
    kind: Literal["egocentric", "allocentric"]
    relation: str | None
    referent: str
    landmarks: list[str]
    frame: Literal["map", "robot"]
    referent_label: str
    landmark_labels: list[str]


def choose_labels(floor: FloorPlan, vocabulary: dict[str, list[str]], rng: np.random.Generator) -> list[str]:
    """The word the guide uses for each room, drawn from its category's names."""
    return [str(vocabulary[r.category][int(rng.integers(len(vocabulary[r.category])))]) for r in floor.rooms]


def narration_moments(floor: FloorPlan, traj: Trajectory) -> list[float]:
    """Times to speak: 1 s in, mid-dwell at each stop, and 40 % along each hallway stretch ≥ 4 m."""
    # The tour opens where it starts (the elevator lobby when there is one).
    times = [min(1.0, 0.5 * traj.duration)] + [0.5 * (s.t0 + s.t1) for s in traj.stops]
    t = np.arange(0.0, traj.duration, 0.25)
    poses = traj.at(t)
    region = floor.region_at(poses[:, :2])
    step = np.concatenate([[0.0], np.hypot(*np.diff(poses[:, :2], axis=0).T)])
    hall = np.array([r >= 0 and floor.rooms[r].category == "hallway" for r in region])
    start = 0
    for i in range(1, len(t) + 1):
        if i == len(t) or region[i] != region[start]:
            if hall[start]:
                dist = np.cumsum(step[start:i]) - step[start]
                if dist[-1] >= _HALL_STRETCH:
                    times.append(float(t[start + int(np.searchsorted(dist, 0.4 * dist[-1]))]))
            start = i
    # Rounded as written to the tour, so pose-dependent truth is evaluated at the stamp the file holds.
    return sorted(round(t, 6) for t in times)


def narrate(
    floor: FloorPlan,
    traj: Trajectory,
    labels: list[str],
    *,
    config: SimulationConfig,
    rng: np.random.Generator,
    geometry: RegionGeometry | None = None,
) -> list[NarrationTruth]:
    """Utterances with their truth, in time order."""
    geo = geometry or RegionGeometry(floor)
    static = geo.static_facts()
    out: list[NarrationTruth] = []
    for t in narration_moments(floor, traj):
        if rng.random() >= config.narration_per_room:
            continue
        pose = traj.at([t])[0]
        cur = int(floor.region_at(pose[None, :2])[0])
        if cur < 0:
            continue
        close = np.linalg.norm(geo.centroid - pose[:2], axis=1) <= _TALK_RADIUS
        # Referents are rooms (hallways serve as landmarks), and "the office is next to the office"
        # says nothing: every region named must carry its own word.
        facts = [f for f in static + geo.pose_facts(pose)
                 if close[f.referent] and floor.rooms[f.referent].category != "hallway"
                 and all(close[k] for k in f.landmarks)
                 and len({labels[k] for k in (f.referent, *f.landmarks)}) == 1 + len(f.landmarks)]
        in_hall = floor.rooms[cur].category == "hallway"
        # Guides rarely name the hallway itself (ICRA 2014 §V-D): from a hallway they point out rooms.
        if facts and (in_hall or rng.random() < config.allocentric_fraction):
            # Relation first (uniformly among those that hold), then one fact of it.
            rels = sorted({f.relation for f in facts})
            rel = rels[int(rng.integers(len(rels)))]
            pick = [f for f in facts if f.relation == rel]
            out.append(_allocentric(t, pick[int(rng.integers(len(pick)))], floor, labels, rng))
        else:
            forms = EGOCENTRIC + (() if in_hall else EGOCENTRIC_ROOM_ONLY)
            text = forms[int(rng.integers(len(forms)))].format(r=labels[cur])
            out.append(NarrationTruth(
                t=t, text=text, kind="egocentric", relation=None, referent=floor.rooms[cur].id, landmarks=[],
                frame="map", referent_label=labels[cur], landmark_labels=[],
            ))
    return out


def _allocentric(t: float, fact: Fact, floor: FloorPlan, labels: list[str], rng: np.random.Generator) -> NarrationTruth:
    forms = ALLOCENTRIC[fact.relation]
    lm = [labels[k] for k in fact.landmarks]
    text = forms[int(rng.integers(len(forms)))].format(
        r=labels[fact.referent], l=lm[0] if lm else "", m=lm[1] if len(lm) > 1 else ""
    )
    return NarrationTruth(
        t=t, text=text, kind="allocentric", relation=fact.relation, referent=floor.rooms[fact.referent].id,
        landmarks=[floor.rooms[k].id for k in fact.landmarks],
        frame="robot" if fact.relation in ROBOT_FRAME else "map",
        referent_label=labels[fact.referent], landmark_labels=lm,
    )
