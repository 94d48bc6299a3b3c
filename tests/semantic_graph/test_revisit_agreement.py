"""weights.revisit_agreeing_chi2 (issue 18, gen:1 seed 1): a particle that never drew a long closure but whose
estimate agrees with it within the match's covariance scores the revisit as the holder does, while a particle
metres off keeps its own (low) term; no map changes, and the option is off by default."""

from __future__ import annotations

import numpy as np
from test_revisit_weight import closure_trio

from mapping.config import SemmapConfig
from mapping.filter.closure_sharing import agreement_chi2, closure_record, holds_pair
from mapping.filter.revisit_agreement import weigh_revisits_agreeing
from mapping.filter.revisit_weight import revisit_log_likelihood
from mapping.trace import Trace


def test_an_agreeing_particle_scores_the_revisit_as_the_holder_and_one_metres_off_does_not() -> None:
    assert SemmapConfig().weights.revisit_agreeing_chi2 is None
    # The agreeing particle closed the loop by another pair, 0.15 m to the side of where the match puts node `last`.
    mapper, _, last, pose, particles = closure_trio(agreeing_offset=np.array([0.0, 0.15, 0.0]))
    cfg, store = mapper.config.weights, mapper.evidence.store
    holder, agreeing, open_ = particles
    rec = closure_record(holder, 0, last, pose)
    assert rec is not None and not holds_pair(agreeing, 0, last)
    assert agreement_chi2(agreeing.est, rec) <= 16.3 < agreement_chi2(open_.est, rec)
    own = [revisit_log_likelihood(p.est, 0, last, store=store, config=cfg) for p in particles]
    assert own[1] < own[0] - 3.0  # REV alone demotes the particle that agrees but never drew the proposal
    before = [p.log_weight for p in particles]
    est = [p.est.copy() for p in particles]
    weigh_revisits_agreeing(particles, [(0, last), (1, 3)], [(0, 0, last, pose)], store=store, config=cfg,
                            threshold=16.3, trace=Trace())  # fmt: skip
    gain = [p.log_weight - w for p, w in zip(particles, before)]
    assert gain[0] >= own[0] and gain[1] >= gain[0] - 1.0  # scored as the match places node `last`
    assert gain[2] == own[2]  # metres off: its own term
    assert all(np.array_equal(p.est, e) for p, e in zip(particles, est))  # the maps are not changed
