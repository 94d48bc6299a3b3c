"""One hall in one region: the pieces eq. 6 cuts a long hall into merge back at the end (merge.uniform_hall)."""

from __future__ import annotations

from collections import Counter

import numpy as np
from loop_worlds import Grid
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.doorways import Passages
from mapping.semantic_graph import SemanticGraphMapper

DOORS = (8.0, 17.0)  # x of the two rooms' 1.2 m doors in the hall's lower wall (y = 17)


def l_hall() -> np.ndarray:
    """An L-shaped hall 3 m wide: up from (1, 1) to y 20, then along to x 26 (y 17-20), with two 6 m x 5 m rooms
    below the long leg, each entered through a 1.2 m door in the hall's lower wall."""
    g = Grid(27.0, 21.0)
    g.walls((0.5, 0.5, 0.5, 20.0), (3.5, 0.5, 3.5, 17.0), (0.5, 0.5, 3.5, 0.5), (0.5, 20.0, 26.0, 20.0),
            (26.0, 17.0, 26.0, 20.0))
    edges = [3.5, *(x for d in DOORS for x in (d - 0.6, d + 0.6)), 26.0]
    for x0, x1 in zip(edges[::2], edges[1::2]):
        g.wall(x0, 17.0, x1, 17.0)  # the hall's lower wall, open at the doors
    for d in DOORS:
        g.room(d - 3.0, 12.0)  # the room's own top wall has its door at d - 0.6 .. d + 0.6
    g.walls((0.5, 5.0, 0.9, 5.0), (3.1, 9.0, 3.5, 9.0), (12.0, 19.6, 12.0, 20.0), (22.0, 17.0, 22.0, 17.4))
    return g.occ


# Up the short leg, along the long one, into each room and back out, on to the end.
PATH = [(2.0, 1.5), (2.0, 18.5), *(p for d in DOORS for p in ((d, 18.5), (d, 14.0), (d, 18.5))), (25.0, 18.5)]


def _hall_regions(config: SemmapConfig) -> list[tuple[int, bool]]:
    """Per seed: the regions the hall's nodes fall in (the exported particle), and whether in any particle a room's
    nodes share the hall's main region."""
    events, t, truth = drive(l_hall(), PATH)
    out = []
    for seed in (0, 1, 2):
        mapper = SemanticGraphMapper(config.with_overrides({"particles.seed": seed})).run(events)
        idx = np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)
        x, y = truth[idx, 0], truth[idx, 1]
        off_doors = np.all([np.abs(x - d) > 0.7 for d in DOORS], axis=0)  # not turning into or out of a door
        hall = [int(n) for n in np.flatnonzero((y > 17.5) & off_doors | (x < 3.5))]
        rooms = [int(n) for n in np.flatnonzero((y < 16.5) & (x > 3.5))]

        def joined(region_of: list[int]) -> bool:
            main = Counter(region_of[n] for n in hall).most_common(1)[0][0]
            return any(region_of[n] == main for n in rooms)

        region_of = mapper.ml_particle().topology.region_of
        out.append((len({region_of[n] for n in hall}), any(joined(p.topology.region_of) for p in mapper.particles)))
    return out


def test_an_l_shaped_hall_is_one_region_and_its_rooms_stay_apart() -> None:
    # eq. 6 cuts the 40 m hall (a chain of nodes that do not all see each other round its corner) into pieces at
    # every seed (the paper, uniform_hall=None); merged back at the end (the default), the hall is one region, and
    # neither room, entered through a door, joins it in any particle: eq. 6's draws may refuse every cut of a short
    # room visit (seed 0 on an AMD EPYC), and merge.uniform_hall_rooms then gives the room its region.
    # merge.uniform_hall_rooms is off by default (it costs topological error on generated floors): without it the
    # property depends on eq. 6's draws and, through floating point, on the CPU.
    base = SemmapConfig(particles=ParticleConfig(count=5)).with_overrides({"merge.uniform_hall_rooms": True})
    assert base.merge.uniform_hall == 0.5
    before = _hall_regions(base.with_overrides({"merge.uniform_hall": None}))
    after = _hall_regions(base)
    assert all(k >= 2 for k, _ in before), before
    assert all(k == 1 and not joined for k, joined in after), (before, after)


def test_hall_width_is_the_median_passage_of_a_uniform_path() -> None:
    p = Passages(slab=0.25)
    widths = [1.0, 3.0, 3.1, 3.0, 2.9, 3.0, 5.0]  # a door, a 3 m hall, then a wide room at the end
    for n in range(len(widths) + 1):
        w = widths[min(n, len(widths) - 1)]
        p.add_scan(n, np.array([[0.0, 0.5 * w], [0.0, -0.5 * w]]), 0.0)
    members = list(range(len(widths) + 1))
    assert p.hall_width(members, door_width=1.3, ratio=1.1, share=0.7, min_stretches=4) == 3.0
    assert p.hall_width(members, door_width=1.3, ratio=1.1, share=0.8, min_stretches=4) is None  # 5 of 7 near 3 m
    assert p.hall_width(members[:4], door_width=1.3, ratio=1.1, share=0.5, min_stretches=4) is None  # 3 stretches
