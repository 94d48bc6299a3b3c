"""benchmarks.mapping.slam_relations' item-4 report (issue 18): how many particles disagree on the ML particle's
closures at the start of the finish round, before its closures and the last resampling."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent / "semantic_graph"))

from test_semantic_graph import REVISIT_PATH  # noqa: E402
from two_room_world import drive, two_rooms  # noqa: E402

from benchmarks.mapping.slam_relations import FinishAgreement, closure_agreement, disagreement  # noqa: E402
from mapping.config import ParticleConfig, RegionConfig, SemmapConfig  # noqa: E402
from mapping.semantic_graph import SemanticGraphMapper  # noqa: E402


def test_the_agreement_is_read_once_at_the_start_of_the_finish_round() -> None:
    events, _, _ = drive(two_rooms()[0], REVISIT_PATH, seed=1)
    finish = FinishAgreement()
    cfg = SemmapConfig(particles=ParticleConfig(count=3, seed=0), regions=RegionConfig(alpha=20.0))
    mapper = SemanticGraphMapper(cfg, observers=[finish])
    finish.progress(mapper)
    for ev in events:
        mapper.push(ev)
    assert finish.agreement is None  # no end-of-tour round yet
    expected = closure_agreement(mapper)
    assert expected, "the revisits give the ML particle closures"
    mapper.finish()
    assert finish.agreement == expected  # read before the round's closures, not overwritten by later rounds
    assert all(1 <= a <= 3 for a in finish.agreement)
    assert disagreement(finish.agreement, 3) == sum(3 - a for a in expected)
    assert disagreement(None, 3) is None
