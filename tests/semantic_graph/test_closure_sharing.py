"""closures.share_agreeing_chi2 (issue 18, gen:1 seed 1): a long closure one particle accepted joins the graph of a
particle that never drew it but already places the two nodes as the match does, with its region edge; a particle
whose estimate is metres off does not take it, and nothing changes with the option off (the default)."""

from __future__ import annotations

import numpy as np
from test_revisit_weight import closure_trio

from mapping.config import SemmapConfig
from mapping.filter.closure_sharing import holds_pair, share_closures
from mapping.geometry import between
from mapping.trace import ClosureShared, EventLog, Trace


def test_a_long_closure_joins_the_particle_that_agrees_with_it_and_not_the_one_metres_off() -> None:
    assert SemmapConfig().closures.share_agreeing_chi2 is None
    mapper, at, last, pose, particles = closure_trio()
    _, agreeing, open_ = particles
    assert np.hypot(*(open_.est[last, :2] - open_.est[0, :2])) > 3.0  # unclosed: the return is metres off
    region = agreeing.topology.region_of
    edge = (min(region[0], region[last]), max(region[0], region[last]))
    assert region[0] != region[last] and edge not in agreeing.topology.accepted
    log = EventLog()
    taken = share_closures(particles, [(0, 0, last, pose)], threshold=16.3,
                           min_gap=mapper.config.weights.revisit_min_gap, trace=Trace([log]))  # fmt: skip
    assert taken == [(1, 0, last)]
    shared = [e for e in log.events if isinstance(e, ClosureShared)]
    assert [(e.particle, e.holder, e.ref_node, e.cur_node) for e in shared] == [(1, 0, 0, last)]
    assert 0.0 <= shared[0].chi2 <= 16.3
    assert holds_pair(agreeing, 0, last) and not holds_pair(open_, 0, last)
    assert edge in agreeing.topology.accepted and edge not in open_.topology.accepted
    # A closure shorter than the gap is not offered.
    assert share_closures(particles, [(0, 0, 5, between(at[0], at[5]))], threshold=16.3, min_gap=30) == []
