"""Candidate regions (issue 19 item 3): a room the laser saw through its door, never entered, is a referent of
allocentric narration; once the robot enters it, the label goes to the room's new region.

The layout is drawn as an occupancy grid and scanned with the simulator's exact ray caster from the nodes' poses
(the robot's real laser model: 181 beams over 180°, facing along the corridor), so the free space comes from real
scans, not from a hand-made grid.
"""

from __future__ import annotations

import math

import numpy as np

from mapping.candidate_regions import candidate_free_space
from mapping.config import LanguageConfig, PoseGraphConfig, SemmapConfig
from mapping.events import ScanEvent
from mapping.filter.nodes import Node
from mapping.filter.particle import Particle
from mapping.filter.pose_graph import PoseGraph
from mapping.filter.topology import Topology
from mapping.language.grounding import Narration
from mapping.semantics import FactorGraphSemantics
from mapping.simulation.raycast import cast_rays

RES = 0.05
HALL = {"hallway": 0.8, "room": 0.1, "open_area": 0.1}
ROOM = {"room": 0.8, "hallway": 0.1, "open_area": 0.1}
LAB = (8.0, 13.0, 2.15, 7.0)  # x0, x1, y0, y1: north of the corridor, door at x 10-11
CLOSED = (14.0, 19.0, 2.15, 7.0)  # north of the corridor, no door: never seen
SOUTH = (8.0, 13.0, -5.0, -0.15)  # south of the corridor, door at x 4-5: seen from the corridor's west end


def layout() -> np.ndarray:
    """Occupied cells (row = y, col = x, origin at (−1, −6) m): a corridor y ∈ [0, 2] along x ∈ [0, 20] and the
    three rooms above."""
    occ = np.ones((int(14 / RES), int(22 / RES)), bool)

    def carve(x0: float, x1: float, y0: float, y1: float) -> None:
        occ[int(round((y0 + 6) / RES)):int(round((y1 + 6) / RES)), int(round((x0 + 1) / RES)):int(round((x1 + 1) / RES))] = False

    carve(0.0, 20.0, 0.0, 2.0)
    for box in (LAB, CLOSED, SOUTH):
        carve(*box)
    carve(10.0, 11.0, 2.0, 2.15)  # the lab's door
    carve(11.0, 12.0, -0.15, 0.0)  # the south room's door
    return occ


def scan_at(occ: np.ndarray, pose: tuple[float, float, float], t: float) -> ScanEvent:
    beams = np.radians(np.arange(-90.0, 90.5, 1.0))
    r = cast_rays(occ[::-1], RES, np.array([[pose[0] + 1.0, pose[1] + 6.0]]), pose[2] + beams, max_range=30.0)
    return ScanEvent(t=t, angle_min=-math.pi / 2, angle_increment=math.radians(1.0), range_min=0.05, range_max=30.0,
                     ranges=np.where(np.isfinite(r), r, np.inf))


class Tour:
    """One particle driven through the layout: nodes with their scans, regions named by the caller."""

    def __init__(self) -> None:
        self.occ = layout()
        self.nodes: list[Node] = []
        self.topology = Topology()
        self.semantics = FactorGraphSemantics()
        self.particle = Particle(id=0, topology=self.topology, poses=PoseGraph(config=PoseGraphConfig()),
                                 semantics=self.semantics, est=np.zeros((0, 3)))

    def drive(self, poses: list[tuple[float, float, float]], appearance: dict[str, float]) -> int:
        """Nodes at ``poses`` (map frame = odometry, exact), in a new region; returns the region."""
        region = self.topology.new_region()
        for pose in poses:
            k = len(self.nodes)
            scan = scan_at(self.occ, pose, float(k))
            self.nodes.append(Node(id=k, t=float(k), odom=np.array(pose), points=scan.points(), scan=scan))
            self.topology.add_node(k, region)
            self.semantics.add_node(k, region)
            self.semantics.observe_appearance(k, "laser", appearance)
        self.particle.est = np.array([n.odom for n in self.nodes])
        return region


def corridor_tour() -> tuple[Tour, int]:
    tour = Tour()
    hall = tour.drive([(float(x), 1.0, 0.0) for x in range(1, 11)], HALL)  # west to east, stops at x = 10
    return tour, hall


def narration(tour: Tour, **language: object) -> Narration:
    cfg = SemmapConfig().model_copy(update={"language": LanguageConfig(**language)})  # type: ignore[arg-type]
    return Narration(cfg.language, free_space=candidate_free_space(cfg, tour.nodes))


def inside(xy: tuple[float, float], box: tuple[float, float, float, float]) -> bool:
    return box[0] <= xy[0] <= box[1] and box[2] <= xy[1] <= box[3]


def test_a_room_seen_through_its_door_is_a_candidate_and_mapped_space_is_not() -> None:
    tour, _ = corridor_tour()
    free = candidate_free_space(SemmapConfig().model_copy(update={"language": LanguageConfig(candidate_regions=True)}),
                                tour.nodes)
    assert free is not None
    found = free.candidates(tour.particle.est)
    lab = [c for c in found if inside(c.centroid, LAB)]
    assert len(lab) == 1 and lab[0].area >= 3.0
    x0, y0, x1, y1 = lab[0].extent
    assert y0 >= 2.0 and x0 >= 8.0 and x1 <= 13.0 and y1 <= 7.0  # the room's free space, not the corridor's
    assert not any(inside(c.centroid, CLOSED) for c in found)  # never seen
    assert not any(c.centroid[1] < 2.0 and c.centroid[1] > 0.0 for c in found)  # the corridor is mapped
    # Off by default: no free space is kept.
    assert candidate_free_space(SemmapConfig(), tour.nodes) is None


def test_the_lab_through_the_door_on_the_left_grounds_to_the_room_seen_and_moves_to_it_when_entered() -> None:
    tour, hall = corridor_tour()
    p = tour.particle
    here = len(tour.nodes) - 1  # x = 10, facing east: the lab's door is on the left
    text = "the lab is through the door on the left"
    # Today's grounding: the corridor is the only region, and it is the robot's own: nothing to ground to.
    today = Narration(LanguageConfig())
    before = today.hear([p], text, node=here)
    assert not p.semantics.label_factors(before.key)
    assert all(g.skipped is not None for g in before.groundings[p.id])
    today.withdraw([p], before.key)

    said = narration(tour, candidate_regions=True)
    heard = said.hear([p], text, node=here)
    through, left = heard.groundings[p.id]
    assert through.skipped == "no_landmark_candidate"  # "the door" is no place label
    assert left.skipped is None and left.regions == {}  # no mapped region gets the label ...
    best, rho = max(left.candidates, key=lambda c: c[1])
    assert inside(best.centroid, LAB) and rho >= LanguageConfig().abstain_below  # ... the room seen through the door does
    assert not p.semantics.label_factors(heard.key)  # a candidate has no node: no factor in the layer
    k = p.semantics.labels.index("lab")
    assert int(np.argmax(p.semantics.label_distribution(hall))) != k

    # The robot enters the lab: the room now holds nodes, the candidate is gone, the re-grounding labels its region.
    lab = tour.drive([(10.5, 2.5, math.pi / 2), (10.5, 3.5, math.pi / 2), (10.5, 4.5, math.pi / 2),
                      (9.5, 4.5, math.pi)], ROOM)
    unlabelled = p.semantics.label_distribution(lab)[k]
    assert said.free_space is not None
    assert not any(inside(c.centroid, LAB) for c in said.free_space.candidates(p.est))
    said.reground([p])
    again = heard.groundings[p.id][1]
    assert set(again.regions) == {lab} and again.regions[lab] >= rho  # all of the clause's mass, now on a factor
    assert not any(inside(c.centroid, LAB) for c, _ in again.candidates)
    assert {node for _, node, _, _ in p.semantics.label_factors(heard.key)} <= set(p.topology.members[lab])
    assert p.semantics.label_distribution(lab)[k] > 3 * unlabelled
    assert p.semantics.label_distribution(lab)[k] > 5 * p.semantics.label_distribution(hall)[k]
