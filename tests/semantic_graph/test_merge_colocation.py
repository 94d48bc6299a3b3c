"""The co-location merge test (``merge.colocation``, issue 19 item 3): two visits of one place merge, two places
that only see into each other do not."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError
from two_room_world import REVISIT_PATH, drive, merged_back, two_rooms

from mapping.config import MergeConfig, ParticleConfig, RegionConfig, SemmapConfig
from mapping.filter.merge import colocated_share
from mapping.semantic_graph import SemanticGraphMapper


def test_colocated_share_counts_the_smaller_regions_nodes_near_the_other() -> None:
    first = np.array([[x, 2.0] for x in np.arange(0.5, 6.0, 1.0)])  # a room crossed along y = 2
    again = first[::2] + [0.3, 0.6]  # the revisit, 0.7 m off the first visit's nodes
    beside = first + [7.0, 0.0]  # the next room along, seen through a wide opening
    assert colocated_share(again, first, radius=1.0) == 1.0
    assert colocated_share(beside, first, radius=1.0) == 0.0
    assert colocated_share(np.vstack([again, beside[:3]]), first, radius=1.0) == 0.5
    assert colocated_share(np.zeros((0, 2)), first, radius=1.0) == 0.0


def test_colocation_is_off_by_default_and_bounded() -> None:
    assert SemmapConfig().merge.colocation is None  # the paper: merges by explained laser points only
    with pytest.raises(ValidationError, match="colocation"):
        MergeConfig(colocation=1.5)
    with pytest.raises(ValidationError, match="colocation_radius"):
        MergeConfig(colocation=0.5, colocation_radius=0.0)


def test_a_revisit_still_merges_back_with_the_colocation_test() -> None:
    # Room A, room B through the door, back into A along the first visit's path: the revisit of A stands where
    # its first visit stood, so the co-location test keeps the merge of test_semantic_graph's revisit run.
    occ, rooms = two_rooms()
    events, t, truth = drive(occ, REVISIT_PATH, seed=1)
    cfg = SemmapConfig(particles=ParticleConfig(count=10, seed=0), regions=RegionConfig(alpha=20.0),
                       merge=MergeConfig(colocation=0.5))
    mapper = SemanticGraphMapper(cfg).run(events)
    merged = merged_back(mapper, t, truth, rooms["A"][2])
    assert merged, "no particle merged the revisit of room A into its first visit"
