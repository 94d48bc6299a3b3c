"""weights.finish_rescore (issue 18 item 4): the finish round's closures reach the particle weight as the change of the
whole map's laser likelihood, so a particle that closed the true loop there outweighs its unclosed twin."""

from __future__ import annotations

import numpy as np
from loop_worlds import drift, ring_corridor
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.metric import update_after_closures
from mapping.filter.weights import map_scores, rescore_after_finish
from mapping.geometry import between
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import EventLog, MapRescored, Trace

RING_PATH = [(4.0, 1.5), (1.5, 1.5), (1.5, 13.5), (19.5, 13.5), (19.5, 1.5), (1.5, 1.5), (1.5, 6.0)]
CLOSURE_SIGMAS = [0.1, 0.1, 0.035]  # a region-edge constraint at the covariance floor


def _drifted_ring(options: dict[str, object], log: EventLog | None = None) -> tuple[SemanticGraphMapper, np.ndarray]:
    """64 m around the ring corridor on odometry turning 0.015 rad/m too much, fed up to (not including) finish:
    the return is metres off the start, so no round closes the loop. Returns the mapper and the nodes' true poses."""
    events, t, truth = drive(ring_corridor(), RING_PATH)
    events = drift(events, turn_per_m=0.015, scale=1.03)
    cfg = SemmapConfig(particles=ParticleConfig(count=2, seed=0)).with_overrides(
        {"nodes.register_consecutive": False, "edges.finish_proposals": "current", **options})
    mapper = SemanticGraphMapper(cfg, observers=[log] if log is not None else [])
    for ev in events:
        mapper.push(ev)
    at = truth[np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)]
    return mapper, at


def test_the_particle_that_closed_the_true_loop_in_the_finish_round_is_heavier() -> None:
    """Two particles alike but for the true closure of the ring (last node onto the first, at its true relative
    pose): rescored over the round, the closed one's revisited scans line up with the first pass and it gains
    weight; the unclosed one gains nothing. Without the rescore (the paper's per-node weight) they tie."""
    mapper, at = _drifted_ring({"weights.finish_rescore": True})
    last = len(mapper.nodes) - 1
    base = mapper.ml_particle()
    closed, open_ = base.copy(new_id=0), base.copy(new_id=1)
    assert np.hypot(*(closed.est[last, :2] - closed.est[0, :2])) > 3.0  # unclosed: the return is metres off
    before = map_scores([closed, open_], evidence=mapper.evidence)
    assert before[0] == before[1]
    # The finish round: only `closed` accepts the true closure.
    closed.poses.add_constraint(0, last, between(at[0], at[last]), sigmas=CLOSURE_SIGMAS)
    update_after_closures(closed)
    w0 = (closed.log_weight, closed.cumulative, open_.log_weight, open_.cumulative)
    assert w0[1] == w0[3]  # tied for the ML pick: the round's closure has not reached the weight
    log = EventLog()
    rescore_after_finish([closed, open_], before, evidence=mapper.evidence, trace=Trace([log]))
    gain = closed.cumulative - w0[1]
    assert gain > 10.0  # the revisits score on the first pass's scans (one aligned scan is worth ~+20)
    assert closed.log_weight - w0[0] == gain
    assert open_.cumulative == w0[3] and open_.log_weight == w0[2]
    events = [e for e in log.events if isinstance(e, MapRescored)]
    assert [(e.particle, round(e.after - e.before, 6)) for e in events] == [(0, round(gain, 6)), (1, 0.0)]


def test_finish_rescore_is_off_by_default_and_on_adds_exactly_the_reported_change() -> None:
    """Off (the default) the finish round leaves every cumulative weight as it was and reports no rescore; on, each
    particle's cumulative weight moves by its reported after − before and nothing else."""
    assert SemmapConfig().weights.finish_rescore is False
    for on in (False, True):
        log = EventLog()
        # No resampling at the end, so each slot is still the particle it was.
        mapper, _ = _drifted_ring({"weights.finish_rescore": on, "particles.resample_ess_fraction": 1e-9}, log)
        before = {p.id: p.cumulative for p in mapper.particles}
        mapper.finish()
        rescored = {e.particle: e.after - e.before for e in log.events if isinstance(e, MapRescored)}
        if not on:
            assert rescored == {} and all(p.cumulative == before[p.id] for p in mapper.particles)
        else:
            assert sorted(rescored) == sorted(before)
            for p in mapper.particles:
                assert abs(p.cumulative - before[p.id] - rescored[p.id]) < 1e-9
