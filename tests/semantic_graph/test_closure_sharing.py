"""closures.share_agreeing_chi2 (issue 18, gen:1 seed 1): a long closure one particle accepted joins the graph of a
particle that never drew it but already places the two nodes as the match does, with its region edge; a particle
whose estimate is metres off does not take it, and nothing changes with the option off (the default)."""

from __future__ import annotations

import numpy as np
from test_revisit_weight import CLOSURE_SIGMAS, _drifted_ring

from mapping.config import SemmapConfig
from mapping.filter.closure_sharing import holds_pair, share_closures
from mapping.filter.metric import update_after_closures
from mapping.geometry import between
from mapping.trace import ClosureShared, EventLog, Trace


def test_a_long_closure_joins_the_particle_that_agrees_with_it_and_not_the_one_metres_off() -> None:
    assert SemmapConfig().closures.share_agreeing_chi2 is None
    mapper, at = _drifted_ring({})
    last = len(mapper.nodes) - 1
    base = mapper.ml_particle()
    holder, agreeing, open_ = base.copy(new_id=0), base.copy(new_id=1), base.copy(new_id=2)
    holder.poses.add_constraint(0, last, between(at[0], at[last]), sigmas=CLOSURE_SIGMAS)
    update_after_closures(holder)
    # The agreeing particle closed the same loop by another pair (node 1): it places node `last` at node 0 too.
    agreeing.poses.add_constraint(1, last, between(at[1], at[last]), sigmas=CLOSURE_SIGMAS)
    update_after_closures(agreeing)
    assert np.hypot(*(open_.est[last, :2] - open_.est[0, :2])) > 3.0  # unclosed: the return is metres off
    particles = [holder, agreeing, open_]
    region = agreeing.topology.region_of
    edge = (min(region[0], region[last]), max(region[0], region[last]))
    assert region[0] != region[last] and edge not in agreeing.topology.accepted
    pose = between(at[0], at[last])
    log = EventLog()
    taken = share_closures(particles, [(0, 0, last, pose)], threshold=16.3, min_gap=mapper.config.weights.revisit_min_gap,
                           trace=Trace([log]))  # fmt: skip
    assert taken == [(1, 0, last)]
    shared = [e for e in log.events if isinstance(e, ClosureShared)]
    assert [(e.particle, e.holder, e.ref_node, e.cur_node) for e in shared] == [(1, 0, 0, last)]
    assert 0.0 <= shared[0].chi2 <= 16.3
    assert holds_pair(agreeing, 0, last) and not holds_pair(open_, 0, last)
    assert edge in agreeing.topology.accepted and edge not in open_.topology.accepted
    # A closure shorter than the gap is not offered.
    assert share_closures(particles, [(0, 0, 5, between(at[0], at[5]))], threshold=16.3, min_gap=30) == []
