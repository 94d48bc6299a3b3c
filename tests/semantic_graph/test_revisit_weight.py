"""weights.revisit_closures (issue 18 item 4): a long closure some particle accepted scores every particle's map of
the revisited place, so the particle that closed the true loop outweighs its unclosed twin, and one whose graph
holds a misplaced closure gains no more than the unclosed one."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from loop_worlds import drift, ring_corridor
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.metric import update_after_closures
from mapping.filter.particle import Particle
from mapping.filter.revisit_weight import revisited_place, weigh_revisits
from mapping.geometry import between, compose
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import EventLog, RevisitWeighted, Trace

RING_PATH = [(4.0, 1.5), (1.5, 1.5), (1.5, 13.5), (19.5, 13.5), (19.5, 1.5), (1.5, 1.5), (1.5, 6.0)]
CLOSURE_SIGMAS = [0.1, 0.1, 0.035]  # a region-edge constraint at the covariance floor


def _drifted_ring(options: dict[str, object]) -> tuple[SemanticGraphMapper, np.ndarray]:
    """The ring corridor on odometry turning 0.015 rad/m too much, fed up to (not including) finish: the return is
    metres off the start. Returns the mapper and the nodes' true poses."""
    events, t, truth = drive(ring_corridor(), RING_PATH)
    events = drift(events, turn_per_m=0.015, scale=1.03)
    cfg = SemmapConfig(particles=ParticleConfig(count=2, seed=0)).with_overrides(
        {"nodes.register_consecutive": False, "edges.finish_proposals": "current", **options})
    mapper = SemanticGraphMapper(cfg)
    for ev in events:
        mapper.push(ev)
    return mapper, truth[np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)]



class ClosureTrio(NamedTuple):
    """The drifted ring's mapper, its nodes' true poses, the last node, the long closure's asserted pose (node 0 to
    the last) and three copies of its ML particle: the closure's holder, one that agrees and one left open."""

    mapper: SemanticGraphMapper
    at: np.ndarray
    last: int
    pose: np.ndarray
    particles: list[Particle]


def closure_trio(agreeing_offset: np.ndarray | None = None) -> ClosureTrio:
    """:func:`_drifted_ring` with its ML particle three times: the holder accepted the closure 0–last as the true
    poses place it; the agreeing one closed the same loop by another pair (node 1 to the last, ``agreeing_offset``
    beside the truth when given), so it places the last node at node 0 too; the open one holds no closure, so its
    return is metres off."""
    mapper, at = _drifted_ring({})
    last = len(mapper.nodes) - 1
    base = mapper.ml_particle()
    holder, agreeing, open_ = base.copy(new_id=0), base.copy(new_id=1), base.copy(new_id=2)
    pose = between(at[0], at[last])
    holder.poses.add_constraint(0, last, pose, sigmas=CLOSURE_SIGMAS)
    update_after_closures(holder)
    other = between(at[1], at[last])
    if agreeing_offset is not None:
        other = compose(other, agreeing_offset)
    agreeing.poses.add_constraint(1, last, other, sigmas=CLOSURE_SIGMAS)
    update_after_closures(agreeing)
    return ClosureTrio(mapper, at, last, pose, [holder, agreeing, open_])

def test_the_true_closure_raises_its_holder_and_a_misplaced_one_gains_less() -> None:
    mapper, at = _drifted_ring({})
    cfg = mapper.config.weights
    last = len(mapper.nodes) - 1
    assert revisited_place(0, last, config=cfg).tolist() == list(range(0, cfg.map_nodes // 2 + 1))
    base = mapper.ml_particle()
    closed, open_, bent = base.copy(new_id=0), base.copy(new_id=1), base.copy(new_id=2)
    assert np.hypot(*(open_.est[last, :2] - open_.est[0, :2])) > 3.0  # unclosed: the return is metres off
    closed.poses.add_constraint(0, last, between(at[0], at[last]), sigmas=CLOSURE_SIGMAS)
    update_after_closures(closed)
    # A closure 0.6 m beside the truth: the graph holds it, so the revisit lands beside the first pass.
    wrong = compose(between(at[0], at[last]), np.array([0.0, 0.6, 0.0]))
    bent.poses.add_constraint(0, last, wrong, sigmas=CLOSURE_SIGMAS)
    update_after_closures(bent)
    before = [(p.log_weight, p.cumulative) for p in (closed, open_, bent)]
    log = EventLog()
    weigh_revisits([closed, open_, bent], [(last, 0), (0, last), (1, 3)], store=mapper.evidence.store, config=cfg,
                   trace=Trace([log]))  # fmt: skip
    gain = [p.cumulative - c for p, (_, c) in zip((closed, open_, bent), before)]
    assert [p.log_weight - lw for p, (lw, _) in zip((closed, open_, bent), before)] == gain
    # The true closure aligns the revisit (~+29); the unclosed twin sees the first pass metres off and the misplaced
    # closure 0.6 m off: neither gains more than a few (measured 2.8 and 1.9).
    assert gain[0] > 20.0 and gain[1] < 5.0 and gain[2] < 5.0
    # One term per particle: (last, 0) and (0, last) are one closure, (1, 3) is too short to count.
    ev = [e for e in log.events if isinstance(e, RevisitWeighted)]
    assert [(e.particle, e.ref_node, e.cur_node) for e in ev] == [(0, 0, last), (1, 0, last), (2, 0, last)]
    assert [round(e.log_likelihood, 9) for e in ev] == [round(g, 9) for g in gain]


def test_off_by_default_and_on_every_accepted_long_closure_weighs_every_particle() -> None:
    """Off (the default) nothing is reported; on, the ring without drift closes its loop during the tour and each
    step's long closures are reported once for each particle."""
    assert SemmapConfig().weights.revisit_closures is False
    events, _, _ = drive(ring_corridor(), RING_PATH)
    for on in (False, True):
        log = EventLog()
        cfg = SemmapConfig(particles=ParticleConfig(count=2, seed=0)).with_overrides(
            {"nodes.register_consecutive": False, "weights.revisit_closures": on})
        mapper = SemanticGraphMapper(cfg, observers=[log])
        for e in events:
            mapper.push(e)
        mapper.finish()
        ev = [e for e in log.events if isinstance(e, RevisitWeighted)]
        if not on:
            assert ev == []
            continue
        assert ev and len(ev) % 2 == 0
        assert all(e.cur_node - e.ref_node >= cfg.weights.revisit_min_gap for e in ev)
        assert [e.particle for e in ev] == [0, 1] * (len(ev) // 2)
