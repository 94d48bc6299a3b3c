"""Grounding narration into a particle's semantic layer (the real factor-graph layer, small exact layouts)."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from mapping.config import LanguageConfig, PoseGraphConfig
from mapping.language.grounding import Narration, exclusive_correspondence, ground_parse
from mapping.language.labels import cooccurrence
from mapping.language.parser import parse_utterance
from mapping.filter.particle import Particle
from mapping.filter.pose_graph import PoseGraph
from mapping.semantics import FactorGraphSemantics
from mapping.filter.topology import Topology

HALL = {"hallway": 0.8, "room": 0.1, "open_area": 0.1}
ROOM = {"room": 0.8, "hallway": 0.1, "open_area": 0.1}


def build(layout: dict[str, tuple[list[tuple[float, float]], dict[str, float]]]) -> tuple[Particle, dict[str, int]]:
    """A particle whose regions hold the given node positions, each node observed with the given appearance."""
    topo, sem = Topology(), FactorGraphSemantics()
    poses: list[tuple[float, float]] = []
    ids: dict[str, int] = {}
    for name, (xy, app) in layout.items():
        rid = topo.new_region()
        ids[name] = rid
        for x, y in xy:
            k = len(poses)
            topo.add_node(k, rid)
            sem.add_node(k, rid)
            sem.observe_appearance(k, "laser", app)
            poses.append((x, y))
    est = np.column_stack([np.array(poses), np.zeros(len(poses))])
    p = Particle(id=0, topology=topo, poses=PoseGraph(config=PoseGraphConfig()), semantics=sem, est=est)
    return p, ids


def room(x: float, y: float) -> list[tuple[float, float]]:
    return [(x - 0.5, y - 0.5), (x + 0.5, y - 0.5), (x + 0.5, y + 0.5), (x - 0.5, y + 0.5)]


LAYOUT = {
    "hall": ([(float(x), 0.0) for x in range(21)], HALL),  # node 0 = the robot's position, facing east
    "near_room": (room(1.0, 3.5), ROOM),  # beside the robot
    "far_room": (room(15.0, 3.5), ROOM),  # down the hall
    "south_room": (room(15.0, -3.5), ROOM),  # down the hall, other side
    "away": (room(10.0, 16.0), ROOM),  # not on the hall
}


def labels_of(p: Particle) -> dict[int, np.ndarray]:
    return {r: p.semantics.label_distribution(r) for r in p.topology.regions()}


def idx(p: Particle, label: str) -> int:
    return p.semantics.labels.index(label)


def test_egocentric_label_raises_only_the_current_region() -> None:
    p, ids = build(LAYOUT)
    before = labels_of(p)
    node = p.topology.members[ids["far_room"]][0]
    ground_parse(p, parse_utterance("this is the kitchen"), node=node, key="u0", cfg=LanguageConfig())
    after = labels_of(p)
    k = idx(p, "kitchen")
    assert after[ids["far_room"]][k] > 5 * before[ids["far_room"]][k]
    assert int(np.argmax(after[ids["far_room"]])) == k
    for name, r in ids.items():
        if name != "far_room":
            assert np.allclose(after[r], before[r])


def test_rejected_utterances_change_no_marginal() -> None:
    p, ids = build(LAYOUT)
    before = labels_of(p)
    for text in ("is this the kitchen?", "go to the kitchen", "this is not the kitchen", "the gym is upstairs",
                 "hello robot", "the kitchen is next to"):
        assert ground_parse(p, parse_utterance(text), node=0, key=text, cfg=LanguageConfig()) == []
    after = labels_of(p)
    assert all(np.array_equal(before[r], after[r]) for r in before)


def test_allocentric_finds_an_unlabelled_hall_by_its_appearance() -> None:
    """Fig. 8: "the lounge is down the hall" with no hall ever named."""
    p, ids = build(LAYOUT)
    before = labels_of(p)
    out = ground_parse(p, parse_utterance("the lounge is down the hall"), node=0, key="u0", cfg=LanguageConfig())
    assert out[0].skipped is None and out[0].label == "lounge"
    # Two rooms really are down the hall: the description is ambiguous between them, and says so.
    assert set(out[0].regions) == {ids["far_room"], ids["south_room"]}
    after = labels_of(p)
    k = idx(p, "lounge")
    gain = {n: after[r][k] / before[r][k] for n, r in ids.items()}
    assert gain["far_room"] > 2.0 and gain["south_room"] > 2.0
    assert gain["near_room"] < 1.01 and gain["away"] < 1.01 and gain["hall"] < 1.01
    # One room down the hall: the named label comes first there.
    p, ids = build({k_: v for k_, v in LAYOUT.items() if k_ != "south_room"})
    ground_parse(p, parse_utterance("the lounge is down the hall"), node=0, key="u0", cfg=LanguageConfig())
    assert int(np.argmax(p.semantics.label_distribution(ids["far_room"]))) == k


def test_robot_frame_relation_and_between() -> None:
    layout = {**LAYOUT, "mid_room": (room(8.0, 3.5), ROOM)}
    p, ids = build(layout)
    cfg = LanguageConfig()
    ground_parse(p, parse_utterance("this is the office"), node=p.topology.members[ids["near_room"]][0], key="a", cfg=cfg)
    ground_parse(p, parse_utterance("this is the conference room"), node=p.topology.members[ids["far_room"]][0],
                 key="b", cfg=cfg)
    out = ground_parse(p, parse_utterance("the lab is between the office and the conference room"), node=0, key="c",
                       cfg=cfg)
    best = max(out[0].regions, key=out[0].regions.get)
    assert best == ids["mid_room"]
    viewer = np.array([8.0, 0.0, 0.0])  # stand in the hall at x = 8 facing east: mid_room is on the left
    node = int(np.argmin(np.linalg.norm(p.est[:, :2] - viewer[:2], axis=1)))
    out = ground_parse(p, parse_utterance("the study is on the left"), node=node, key="d", cfg=cfg)
    assert max(out[0].regions, key=out[0].regions.get) == ids["mid_room"]


def test_withdraw_restores_the_marginals_exactly() -> None:
    p, ids = build(LAYOUT)
    before = labels_of(p)
    narration = Narration(LanguageConfig())
    heard = narration.hear([p], "the lounge is down the hall", node=0)
    assert heard.regions_changed(p.id)
    assert not all(np.allclose(before[r], labels_of(p)[r]) for r in before)
    narration.withdraw([p], heard.key)
    after = labels_of(p)
    assert all(np.allclose(before[r], after[r], atol=1e-12) for r in before)


def test_factors_follow_their_node_through_a_split() -> None:
    p, ids = build(LAYOUT)
    r = ids["far_room"]
    node = p.topology.members[r][0]
    ground_parse(p, parse_utterance("we are in the lab"), node=node, key="u", cfg=LanguageConfig())
    moved = p.topology.members[r][2:]
    new = p.topology.split(r, moved)
    p.semantics.split(r, new, moved)
    k = idx(p, "lab")
    assert p.semantics.label_distribution(r)[k] > p.semantics.label_distribution(new)[k] + 0.2


def test_unknown_label_is_tied_to_its_nearest_category(caplog: pytest.LogCaptureFixture) -> None:
    p, ids = build(LAYOUT)
    node = p.topology.members[ids["far_room"]][0]
    with caplog.at_level(logging.WARNING):
        out = ground_parse(p, parse_utterance("this is the cafeteria"), node=node, key="u", cfg=LanguageConfig())
    # a new label value of the lounge category (issue 5), not the lounge's first word
    assert out[0].label == "cafeteria" and "cafeteria" in p.semantics.labels
    assert "cafeteria" in caplog.text and "lounge" in caplog.text
    out = ground_parse(p, parse_utterance("this is the zorblax"), node=node, key="v", cfg=LanguageConfig())
    assert out[0].skipped == "unknown_label"


def test_reground_sees_regions_mapped_after_the_utterance() -> None:
    """An utterance about a room not mapped yet: re-grounding at the next utterance moves it there."""
    p, ids = build({k: v for k, v in LAYOUT.items() if k in ("hall", "near_room")})
    narration = Narration(LanguageConfig())
    first = narration.hear([p], "the lounge is down the hall", node=0)
    assert first.regions_changed(p.id) in ([], [ids["near_room"]])
    # The robot drives on and maps the far room.
    far = p.topology.new_region()
    for x, y in room(15.0, 3.5):
        k = p.topology.n_nodes
        p.topology.add_node(k, far)
        p.semantics.add_node(k, far)
        p.semantics.observe_appearance(k, "laser", ROOM)
        p.est = np.vstack([p.est, [x, y, 0.0]])
    narration.hear([p], "hello robot", node=0)
    assert far in first.regions_changed(p.id)
    k = idx(p, "lounge")
    assert int(np.argmax(p.semantics.label_distribution(far))) == k


def test_exclusive_correspondence_is_the_exact_marginal_of_one_referent() -> None:
    """Brute force over "which region is the referent" (or none) against one label factor per region."""
    p, ids = build(LAYOUT)
    sem = p.semantics
    regions = [ids[n] for n in ("hall", "near_room", "far_room", "south_room")]
    co = cooccurrence(sem)
    w = idx(p, "lounge")
    prior = np.array([0.3, 0.1, 0.25, 0.15])  # P(referent = f); 0.2 left for "none of these"
    before = [sem.label_distribution(r) for r in regions]
    heard = np.array([float(b @ co[:, w]) for b in before])
    rho = exclusive_correspondence(prior, heard, len(sem.labels))
    L = len(sem.labels)
    for f, r in enumerate(regions):
        # Σ_z P(z) Π_g P(Λ_g | ·) P(w | Λ_z), the others summed out, normalised over Λ_f
        exact = before[f] * (prior[f] * co[:, w] + sum(prior[g] * heard[g] for g in range(4) if g != f)
                             + (1 - prior.sum()) / L)
        sem.observe_label(p.topology.members[r][0], "lounge", float(rho[f]), key=f"k{f}")
        assert np.allclose(sem.label_distribution(r), exact / exact.sum(), atol=1e-12)
        sem.retract(f"k{f}")
    # Uninformative competitors: the prior itself.
    flat = exclusive_correspondence(prior, np.full(4, 1.0 / L), L)
    assert np.allclose(flat, prior)
    # The hall cannot be a lounge: it hands its share to the rooms, which end above their prior.
    assert heard[0] < 0.5 / L and rho[2] > prior[2] and rho[3] > prior[3]


def test_a_labelled_competitor_explains_the_word_away() -> None:
    """"the kitchen is down the hall" when one of the two rooms down the hall was already called the kitchen."""
    rho = {}
    for exclusive in (True, False):
        p, ids = build(LAYOUT)
        cfg = LanguageConfig(exclusive_referent=exclusive)
        ground_parse(p, parse_utterance("this is the kitchen"), node=p.topology.members[ids["south_room"]][0],
                     key="a", cfg=cfg)
        out = ground_parse(p, parse_utterance("the kitchen is down the hall"), node=0, key="b", cfg=cfg)
        rho[exclusive] = {n: out[0].regions.get(r, 0.0) for n, r in ids.items()}
    assert rho[False]["far_room"] == pytest.approx(rho[False]["south_room"], rel=0.2)  # geometry alone: a tie
    assert rho[True]["south_room"] > 1.5 * rho[True]["far_room"]
    assert rho[True]["far_room"] < rho[False]["far_room"]


def test_relation_sharpness_is_a_power_of_the_relation_score() -> None:
    """γ = 1 is the plain model; γ > 1 shifts a clause's mass to the regions that fit the relation best."""
    layout = {**LAYOUT, "mid_room": (room(8.0, 3.5), ROOM), "ahead_left": (room(11.0, 4.0), ROOM)}
    viewer = np.array([8.0, 0.0, 0.0])  # in the hall at x = 8 facing east: mid_room at 90°, ahead_left at ≈ 53°

    def ground(sharpness: dict[str, float]) -> dict[int, float]:
        p, ids = build(layout)
        node = int(np.argmin(np.linalg.norm(p.est[:, :2] - viewer[:2], axis=1)))
        cfg = LanguageConfig(relation_sharpness=sharpness)
        out = ground_parse(p, parse_utterance("the study is on the left"), node=node, key="u", cfg=cfg)
        return {n: out[0].regions.get(r, 0.0) for n, r in ids.items()}

    plain, one, sharp = ground({}), ground({"left_of": 1.0}), ground({"left_of": 3.0})
    assert plain == one
    assert plain["ahead_left"] > 0.02  # partly on the left: a share of the clause
    assert sharp["mid_room"] > plain["mid_room"]
    assert sharp["mid_room"] / max(sharp["ahead_left"], 1e-9) > 3 * plain["mid_room"] / plain["ahead_left"]
    assert ground({"behind": 3.0}) == plain  # another relation's γ changes nothing here


def test_relation_floor_gives_every_region_a_share_but_not_the_landmark() -> None:
    p, ids = build(LAYOUT)
    plain = ground_parse(p, parse_utterance("the lounge is down the hall"), node=0, key="u", cfg=LanguageConfig())
    p2, _ = build(LAYOUT)
    cfg = LanguageConfig(relation_floor={"down": 0.2}, min_correspondence=0.0)
    floored = ground_parse(p2, parse_utterance("the lounge is down the hall"), node=0, key="u", cfg=cfg)
    assert ids["away"] not in plain[0].regions and floored[0].regions[ids["away"]] > 0.0
    assert ids["hall"] not in floored[0].regions  # the landmark is never its own referent
    # The rooms that are down the hall still come first.
    top = sorted(floored[0].regions, key=floored[0].regions.get, reverse=True)[:2]
    assert set(top) == {ids["far_room"], ids["south_room"]}


def test_context_chain_matches_the_relation_model_on_all_regions() -> None:
    """The grounding prefilters corridor pieces by their nodes' distance to the hall's axis; same answer."""
    from mapping.language.grounding import _Context
    from mapping.language.relations import corridor_chain

    layout = {"piece1": ([(float(x), 0.0) for x in range(11)], HALL),
              "piece2": ([(float(x), 0.0) for x in range(12, 22)], HALL),
              "side": ([(float(x), 6.0) for x in range(0, 21, 2)], HALL),
              **{k: v for k, v in LAYOUT.items() if k != "hall"}}
    p, ids = build(layout)
    ctx = _Context(p, 0, LanguageConfig())
    others = [g for g in ctx.regions if g != ids["piece1"]]
    full = [others[i] for i in corridor_chain(ctx.shape(ids["piece1"]), [ctx.shape(g) for g in others])]
    assert ctx.chain(ids["piece1"]) == full == [ids["piece2"]]
    # "at the end of the hall" said in piece 1 goes past the cut: the room beyond piece 2's end, not the cut.
    p, ids = build({**layout, "end_room": (room(24.0, 0.0), ROOM), "cut_room": (room(11.0, 3.5), ROOM)})
    out = ground_parse(p, parse_utterance("the kitchen is at the end of the hall"), node=0, key="u", cfg=LanguageConfig())
    got = {n: out[0].regions.get(r, 0.0) for n, r in ids.items()}
    assert got["end_room"] > 2 * got["cut_room"] and got["end_room"] > got["far_room"]  # (flattened by γ = 0.25)


def test_referent_salience_prefers_the_place_near_the_guide() -> None:
    # near_room and far_room are equally "near the hall"; the guide stands at node 0, 3.6 m from one, 15.4 m from the other
    out = {}
    for sigma in (None, 10.0):
        p, ids = build(LAYOUT)
        g = ground_parse(p, parse_utterance("the kitchen is near the hallway"), node=0, key="u0",
                         cfg=LanguageConfig(referent_salience=sigma))[0]
        out[sigma] = (g.regions.get(ids["near_room"], 0.0), g.regions.get(ids["far_room"], 0.0))
    assert out[None][0] == pytest.approx(out[None][1], rel=0.05)
    assert out[10.0][0] > 3 * out[10.0][1]


def test_weigh_particles_favours_the_segmentation_that_explains_the_label() -> None:
    """``weigh_particles``: "this is the kitchen" said in a room weighs a particle whose current region is that room
    above one that holds the room inside the corridor's region, by exactly the ratio of the label's predictive
    likelihoods; off (the default) the weights do not move."""
    split, ids = build({"hall": ([(float(x), 0.0) for x in range(10)], HALL), "kitchen": (room(12.0, 0.0), ROOM)})
    joined, jids = build({"hall": ([(float(x), 0.0) for x in range(10)] + room(12.0, 0.0), HALL)})
    for k in range(10, 14):  # the joined particle saw the same room appearance on the same nodes
        joined.semantics.observe_appearance(k, "laser", ROOM)
    joined.id = 1
    node = 13
    rho = LanguageConfig().egocentric_correspondence
    expect = [p.semantics.label_log_likelihood(node, "kitchen", rho) for p in (split, joined)]
    assert expect[0] > expect[1] + 0.5
    Narration(LanguageConfig()).hear([split, joined], "this is the kitchen", node=node)
    assert split.log_weight == joined.log_weight == 0.0
    split.semantics.retract("utterance:0"), joined.semantics.retract("utterance:0")
    Narration(LanguageConfig(weigh_particles=True)).hear([split, joined], "this is the kitchen", node=node)
    assert split.log_weight == pytest.approx(expect[0]) and joined.log_weight == pytest.approx(expect[1])
    assert split.cumulative - joined.cumulative == pytest.approx(expect[0] - expect[1])
    # a rejected or allocentric utterance does not weigh
    Narration(LanguageConfig(weigh_particles=True)).hear([split, joined], "is this the kitchen?", node=node)
    assert split.log_weight == pytest.approx(expect[0])


def test_label_log_likelihood_is_the_bayes_normaliser_of_the_label_update() -> None:
    """P(Λ | λ) = P(Λ) p(λ | Λ) / p(λ): the label marginal after "this is the lounge" is the one before, times the
    factor, divided by exp(label_log_likelihood)."""
    p, ids = build(LAYOUT)
    r = ids["far_room"]
    node = p.topology.members[r][0]
    sem = p.semantics
    before = sem.label_distribution(r)
    ll = sem.label_log_likelihood(node, "lounge", 0.8)
    factor = 0.8 * cooccurrence(sem)[:, sem.labels.index("lounge")] + 0.2 / len(sem.labels)
    sem.observe_label(node, "lounge", 0.8, key="u")
    assert np.allclose(sem.label_distribution(r), before * factor / np.exp(ll), atol=1e-12)
    assert sem.label_log_likelihood(node, "no_such_place", 0.8) is None


def test_walked_adjacency_leaves_out_scan_matched_edges() -> None:
    """``adjacency="walked"``: "next to" and "through" count only regions the robot walked between, not a
    loop-closure edge (which joins two visits of one place); "graph" (the default) counts both."""
    from mapping.language.grounding import _Context

    p, ids = build({"hall": ([(float(x), 0.0) for x in range(10)], HALL), "room": (room(12.0, 0.0), ROOM),
                    "far": (room(12.0, 8.0), ROOM)})
    hall, rm, far = ids["hall"], ids["room"], ids["far"]
    p.topology.accept_edge(hall, far)
    assert p.topology.adjacency() == {(hall, rm), (rm, far), (hall, far)}
    assert p.topology.adjacency(walked_only=True) == {(hall, rm), (rm, far)}
    graph = _Context(p, 0, LanguageConfig())
    walked = _Context(p, 0, LanguageConfig(adjacency="walked"))
    assert graph.adjacent(hall).tolist() == [False, True, True]
    assert walked.adjacent(hall).tolist() == [False, True, False]


def test_robot_frame_relations_use_the_pose_when_the_words_were_said() -> None:
    """``offset`` (the odometry motion since the latest node, ``utterance_pose = "odometry"``): the robot at node 0
    faces east along the hall; turned on the spot (no new node), "the lounge is in front of us" means the far room
    only when the turn is counted."""
    rho: dict[str, float] = {}
    for name, offset in (("at the node", None), ("turned back", np.array([0.0, 0.0, np.pi]))):
        p, ids = build({"hall": ([(float(x), 0.0) for x in range(-10, 11)], HALL), "east": (room(8.0, 1.5), ROOM),
                        "west": (room(-8.0, 1.5), ROOM)})
        node = 10  # x = 0
        out = ground_parse(p, parse_utterance("the lounge is in front of us"), node=node, key="u", cfg=LanguageConfig(),
                           offset=offset)
        rho[name] = out[0].regions.get(ids["west"], 0.0) - out[0].regions.get(ids["east"], 0.0)
    assert rho["at the node"] < 0 < rho["turned back"]
