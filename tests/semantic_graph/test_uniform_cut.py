"""A cut inside a hall or corridor, where the path goes on as wide as it is (regions.uniform_alpha)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from loop_worlds import ring_corridor
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.doorways import Passages
from mapping.semantic_graph import SemanticGraphMapper


def _passages(widths: list[float]) -> Passages:
    """Nodes 0..len(widths), the stretch n -> n + 1 of clearance ``widths[n]``."""
    def at(w: float) -> np.ndarray:
        return np.array([[0.0, 0.5 * w], [0.0, -0.5 * w]])

    p = Passages(slab=0.25)
    for n in range(len(widths) + 1):
        p.add_scan(n, at(widths[max(n - 1, 0)]), 0.0)  # its own scan, where the stretch before it ended
        if n < len(widths):
            p.add_scan(n, at(widths[n]), 0.0)  # the scans after it
    return p


def test_uniformity_is_the_change_of_width_through_the_cut() -> None:
    # Nodes 0-4 a 3 m hall, 5-8 a 1 m door then a 5 m room.
    p = _passages([3.0, 3.0, 3.0, 3.0, 1.0, 5.0, 5.0, 5.0])
    members = list(range(9))
    assert p.uniformity(members, [0, 1], door_width=1.3, reach=2) == pytest.approx(0.0)  # inside the hall
    assert p.uniformity(members, [0, 1, 2, 3, 4], door_width=1.3, reach=2) == math.inf  # through the door
    # Cut between the door and the room: 1 m, then 5 m on the room's side.
    assert p.uniformity(members, [0, 1, 2, 3, 4, 5], door_width=0.9, reach=2) == pytest.approx(math.log(5.0))
    assert p.uniformity(members, [0], door_width=1.3, reach=2) == math.inf  # no stretch on the older side
    assert p.uniformity([0, 2], [0], door_width=1.3, reach=2) is None  # no crossing


# Up the ring corridor's left side, along its top and down its right side: 42 m of a 2 m wide corridor.
LEGS = [(1.5, 1.5), (1.5, 13.5), (19.5, 13.5), (19.5, 1.5)]


def _regions(config: SemmapConfig) -> list[int]:
    events, _, _ = drive(ring_corridor(), LEGS)
    out = []
    for seed in (0, 1, 2):
        mapper = SemanticGraphMapper(config.with_overrides({"particles.seed": seed})).run(events)
        out.append(len(set(mapper.ml_particle().topology.region_of)))
    return out


def test_a_corridor_driven_along_is_cut_less() -> None:
    # The corridor is a chain of nodes that do not all see each other round its corners: eq. 6 with the paper's
    # single alpha cuts it in three at every seed (measured: 3, 3, 3); its cuts cross the path where it is as wide
    # as either side, so uniform_alpha keeps it in one or two regions. About the cuts eq. 6 makes, so without the
    # end-of-tour hall merge (merge.uniform_hall, test_hall_merge.py), which joins the pieces afterwards.
    base = SemmapConfig(particles=ParticleConfig(count=5)).with_overrides({"merge.uniform_hall": None})
    before = _regions(base)
    after = _regions(base.with_overrides({"regions.uniform_alpha": 1e4}))
    assert min(before) >= 3, before
    assert max(after) <= 2 and all(a < b for a, b in zip(after, before)), (before, after)
