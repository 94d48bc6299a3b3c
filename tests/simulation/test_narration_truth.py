"""Every utterance is true in the floor's geometry when said, checked by this test's own rules."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage
from scipy.spatial import cKDTree

from sim_helpers import cell_of
from mapping.config import SimulationConfig
from mapping.simulation import generated_floor, ipa_floor, load_vocabulary, simulate_tour
from mapping.simulation.simulator import Tour

CROSS = ndimage.generate_binary_structure(2, 1)


class Checker:
    """Independent implementation of the relation rules in docs/simulator.md."""

    def __init__(self, tour: Tour) -> None:
        self.floor = tour.floor
        self.ids = {r.id: r.index for r in tour.floor.rooms}
        self.ri = tour.floor.room_index
        self.res = tour.floor.resolution

    def mask(self, k: int) -> np.ndarray:
        return self.ri == k

    def xy(self, mask: np.ndarray) -> np.ndarray:
        r, c = np.nonzero(mask)
        h = self.ri.shape[0]
        return np.column_stack([(c + 0.5) * self.res, (h - r - 0.5) * self.res])

    def region(self, p: np.ndarray) -> int:
        r, c = cell_of(self.floor, p)
        return int(self.ri[r[0], c[0]])

    def touching(self, a: int, b: int) -> np.ndarray:
        """a's pixels with a 4-neighbour in b."""
        return self.mask(a) & ndimage.binary_dilation(self.mask(b), structure=CROSS)

    def next_to(self, a: int, b: int) -> bool:
        return int(self.touching(a, b).sum()) >= 3

    def door(self, a: int, b: int) -> np.ndarray:
        return self.xy(self.touching(a, b)).mean(axis=0)

    def centroid(self, k: int) -> np.ndarray:
        return self.xy(self.mask(k)).mean(axis=0)

    def is_hall(self, k: int) -> bool:
        return self.floor.rooms[k].category == "hallway"

    def near(self, a: int, b: int) -> bool:
        d, _ = cKDTree(self.xy(self.mask(a))).query(self.xy(self.mask(b)), k=1)
        return float(d.min()) <= 1.0 + self.res

    def hallway_of(self, *rooms: int) -> list[int]:
        return [h for h in range(len(self.floor.rooms)) if self.is_hall(h) and all(self.next_to(r, h) for r in rooms)]


def bearing_deg(v: np.ndarray, heading: float) -> float:
    b = math.degrees(math.atan2(v[1], v[0]) - heading)
    return (b + 180.0) % 360.0 - 180.0


def cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1, 1)))


def check(tour: Tour, chk: Checker, n) -> None:  # noqa: C901 - one branch per relation
    pose = tour.trajectory.at([n.t])[0]
    p = pose[:2]
    cur = chk.region(p)
    ref = chk.ids[n.referent]
    lms = [chk.ids[x] for x in n.landmarks]
    vocab = load_vocabulary()
    assert n.referent_label in vocab[tour.floor.rooms[ref].category]
    assert n.referent_label in n.text
    for k, word in zip(lms, n.landmark_labels):
        assert word in vocab[tour.floor.rooms[k].category] and word in n.text
    if n.kind == "egocentric":
        assert cur == ref, n
        return
    rel = n.relation
    if rel == "next_to":
        assert chk.next_to(ref, lms[0]), n
    elif rel == "near":
        assert chk.near(ref, lms[0]), n
    elif rel == "down":
        (hall,) = lms
        assert chk.is_hall(hall) and cur == hall and chk.next_to(ref, hall)
        d = chk.door(ref, hall)
        assert np.linalg.norm(d - p) >= 4.0
        s = np.linspace(0, 1, int(np.linalg.norm(d - p) / 0.025) + 2)[:, None]
        pts = p + s * (d - p)
        r, c = cell_of(chk.floor, pts)
        off = ~np.isin(chk.ri[r, c], [hall, ref])
        assert off.sum() <= 2, n  # at most a grazed pixel corner
    elif rel == "at_end_of":
        (hall,) = lms
        assert chk.is_hall(hall) and chk.next_to(ref, hall)
        xy = chk.xy(chk.mask(hall))
        c0 = xy.mean(axis=0)
        axis = np.linalg.svd(xy - c0, full_matrices=False)[2][0]
        s = (xy - c0) @ axis
        sd = (chk.door(ref, hall) - c0) @ axis
        assert sd >= s.max() - 2.0 or sd <= s.min() + 2.0, n
    elif rel == "across_from":
        (other,) = lms
        halls = [h for h in chk.hallway_of(ref, other)]
        ok = False
        for h in halls:
            dr, do = chk.door(ref, h), chk.door(other, h)
            nr = (dr - chk.centroid(ref)) / np.linalg.norm(dr - chk.centroid(ref))
            no = (do - chk.centroid(other)) / np.linalg.norm(do - chk.centroid(other))
            sep = do - dr
            ok |= nr @ no <= -0.7 and np.linalg.norm(sep) <= 6.0 and abs(cross(sep, nr)) <= 2.0
        assert ok, n
    elif rel == "past":
        (lm,) = lms
        assert chk.is_hall(cur) and chk.next_to(ref, cur) and chk.next_to(lm, cur)
        vl, vr = chk.door(lm, cur) - p, chk.door(ref, cur) - p
        heading = np.array([math.cos(pose[2]), math.sin(pose[2])])
        assert np.linalg.norm(vl) >= 1.0 and angle_deg(vl, heading) <= 60.0
        assert angle_deg(vl, vr) <= 20.0 and np.linalg.norm(vr) >= np.linalg.norm(vl) + 2.0, n
    elif rel == "between":
        a, b = lms
        ok = False
        for h in chk.hallway_of(ref, a, b):
            da, db, dr = chk.door(a, h), chk.door(b, h), chk.door(ref, h)
            ab = db - da
            s = (dr - da) @ ab / (ab @ ab)
            off = abs(cross(dr - da, ab)) / np.linalg.norm(ab)
            ok |= 0.15 <= s <= 0.85 and off <= 3.0 and np.linalg.norm(ab) <= 20.0
        assert ok, n
    elif rel in ("in_front_of", "behind", "left_of", "right_of"):
        assert cur != ref and not lms
        v = chk.centroid(ref) - p
        assert np.linalg.norm(v) <= 12.0
        b = bearing_deg(v, pose[2])
        want = {"in_front_of": abs(b) <= 30, "behind": abs(b) >= 150,
                "left_of": 60 <= b <= 120, "right_of": -120 <= b <= -60}[rel]
        assert want, (n, b)
    else:
        pytest.fail(f"relation {rel} has no check")


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_every_utterance_is_true_on_generated_floors(seed: int) -> None:
    cfg = SimulationConfig(tour_rooms=6, narration_per_room=1.0, allocentric_fraction=0.7)
    tour = simulate_tour(generated_floor(seed=seed), config=cfg, rng=np.random.default_rng(seed))
    chk = Checker(tour)
    assert len(tour.narration) >= 5
    kinds = {n.kind for n in tour.narration}
    assert kinds == {"egocentric", "allocentric"}
    for n in tour.narration:
        check(tour, chk, n)
    utt = [e for e in tour.events if e.type == "utterance"]
    assert [(e.t, e.text) for e in utt] == [(n.t, n.text) for n in tour.narration]


def test_utterances_true_on_real_map(shared_data) -> None:
    cfg = SimulationConfig(tour_rooms=5, narration_per_room=1.0, allocentric_fraction=0.8)
    tour = simulate_tour(ipa_floor("lab_intel", data_dir=shared_data), config=cfg, rng=np.random.default_rng(4))
    chk = Checker(tour)
    assert sum(n.kind == "allocentric" for n in tour.narration) >= 3
    for n in tour.narration:
        check(tour, chk, n)


def test_many_relation_kinds_are_used() -> None:
    """Narration alone (no sensors): over a few floors the guide uses most relations, all of them true."""
    from mapping.simulation.narration import choose_labels, narrate
    from mapping.simulation.tour_plan import plan_tour
    from mapping.simulation.trajectory import drive

    rels: set[str] = set()
    cfg = SimulationConfig(tour_rooms=10, narration_per_room=1.0, allocentric_fraction=1.0)
    for seed in range(4):
        floor = generated_floor(seed=seed)
        rng = np.random.default_rng(seed)
        traj = drive(plan_tour(floor, config=cfg, rng=rng), config=cfg)
        labels = choose_labels(floor, load_vocabulary(), rng)
        narration = narrate(floor, traj, labels, config=cfg, rng=rng)
        view = type("T", (), {"floor": floor, "trajectory": traj})()
        chk = Checker(view)  # type: ignore[arg-type]
        for n in narration:
            check(view, chk, n)  # type: ignore[arg-type]
        rels |= {n.relation for n in narration if n.relation}
    assert len(rels) >= 6, rels
