"""``regions.visibility_corridor``: two nodes in a corridor narrower than ``visibility_aperture`` see each other
along it, while a room seen through a narrower door from that corridor stays not co-visible (docs/semantic-graph.md,
"Corridors narrower than a door")."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import SemmapConfig
from mapping.filter.covisibility import covisibility
from tests.mapping_core.test_covisibility_narrowing import grid, node


@pytest.fixture(scope="module")
def narrow_corridor() -> np.ndarray:
    """A corridor 1.1 m wide (y in [0, 1.1]), 10 m long, and a room (x in [4, 8], y in [1.1, 5]) behind a 0.8 m
    door at x in [5.6, 6.4]."""
    return grid([(0, 0, 10, 0), (0, 0, 0, 1.1), (10, 0, 10, 1.1), (0, 1.1, 5.6, 1.1), (6.4, 1.1, 10, 1.1),
                 (4, 1.1, 4, 5), (8, 1.1, 8, 5), (4, 5, 8, 5)], 10.1, 5.1)


def test_nodes_along_a_corridor_narrower_than_a_door_are_covisible_with_visibility_corridor(narrow_corridor):
    cfg = SemmapConfig().with_overrides({"regions.visibility_corridor": 0.9}).regions
    assert cfg.visibility_corridor == 0.9 and SemmapConfig().regions.visibility_corridor is None
    pa, pb, pr = (1.0, 0.55, 0.0), (2.1, 0.55, 0.0), (6.0, 2.6, 1.5708)  # pr: in the room, past the door
    (a, clear_a), (b, clear_b), (r, clear_r) = (node(narrow_corridor, p) for p in (pa, pb, pr))
    assert clear_a == pytest.approx(1.1, abs=0.15) and clear_r > 3.0
    aperture = cfg.visibility_aperture
    # Without the option the corridor's walls bound the opening to 1.1 m < 1.3 m: not co-visible (eq. 6's cut is free).
    assert covisibility(a, np.array(pa), b, np.array(pb), margin=0.3, min_aperture=aperture) == 0.0
    corridor = cfg.visibility_corridor * max(clear_a, clear_b)
    assert covisibility(a, np.array(pa), b, np.array(pb), margin=0.3, min_aperture=aperture, corridor=corridor) == 1.0
    # The room behind the 0.8 m door: the wider clearance is the room's, so the door stays a doorway.
    pc = (6.0, 0.55, 1.5708)  # in the corridor, facing the door
    c, clear_c = node(narrow_corridor, pc)
    corridor = cfg.visibility_corridor * max(clear_c, clear_r)
    assert covisibility(c, np.array(pc), r, np.array(pr), margin=0.3, min_aperture=aperture, corridor=corridor) == 0.0
