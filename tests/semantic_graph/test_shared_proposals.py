"""closures.share_proposals_chi2 (issue 18): a long closure one particle accepted is proposed to a particle that
never drew it but already places the two nodes as the match does; that particle verifies it by its own scan match
and merges the two places (step 1c), where closures.share_agreeing_chi2 hands over a region edge only. A particle
metres off is not offered the proposal; the option is off by default."""

from __future__ import annotations

from test_revisit_weight import closure_trio

from mapping.config import SemmapConfig
from mapping.filter.closure_sharing import holds_pair
from mapping.filter.closures import ClosureCheck
from mapping.filter.merge import RegionMerge
from mapping.filter.shared_proposals import shared_offers, shared_round
from mapping.geometry import between
from mapping.trace import Trace


def test_an_agreeing_particle_verifies_the_shared_proposal_itself_and_merges_the_two_passes() -> None:
    assert SemmapConfig().closures.share_proposals_chi2 is None
    mapper, at, last, pose, particles = closure_trio()
    _, agreeing, open_ = particles
    topo = agreeing.topology
    assert topo.region_of[0] != topo.region_of[last]
    offers = shared_offers(particles, [(0, 0, last, pose)], threshold=16.3,
                           min_gap=mapper.config.weights.revisit_min_gap)
    assert [o[:4] for o in offers] == [(1, 0, 0, last)]  # the agreeing particle only: the open one is metres off
    trace = Trace()
    rnd = shared_round(agreeing, 0, last, window=mapper.config.search_window, at_finish=False, trace=trace)
    accepted = ClosureCheck(mapper.config, mapper.evidence, trace).verify(agreeing, rnd, particles)
    assert len(accepted) == 1 and holds_pair(agreeing, accepted[0].match.ref_node, accepted[0].match.cur_node)
    RegionMerge(mapper.config, mapper.evidence, trace).merge(agreeing, rnd, accepted)
    assert agreeing.topology.region_of[0] == agreeing.topology.region_of[last]  # its own match, its own merge
    assert not any(holds_pair(open_, 0, n) for n in range(last - 5, last + 1))
    # A closure shorter than the gap is not offered.
    assert shared_offers(particles, [(0, 0, 5, between(at[0], at[5]))], threshold=16.3, min_gap=30) == []
