"""merge.hallway_gap_places: a region holding a stretch of corridor and the office entered from it is judged per side
of its best normalised cut, so the office does not ride into the corridor with the stretch; a corridor piece the
laser reads as room still merges."""

from __future__ import annotations

import numpy as np
from two_room_world import drive, walled

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.hallway_merge import hallway_belief, hallway_refused, place_refused
from mapping.filter.merge_covisibility import region_covisibility
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantics import FactorGraphSemantics, default_semantic_model

ROOM = {"room": 0.65, "hallway": 0.2, "open_area": 0.15}
HALL = {"room": 0.2, "hallway": 0.65, "open_area": 0.15}
# Along the corridor to its west end, into office A, through its side door into office B, round it, back the same way.
PATH = [(11.5, 1.4), (1.5, 1.4), (3.0, 1.4), (3.0, 4.0), (5.5, 4.0), (5.5, 5.0), (8.0, 5.0), (11.5, 3.5),
        (11.5, 6.5), (8.0, 6.5), (5.5, 5.0), (1.5, 5.0), (3.0, 3.5), (3.0, 1.4), (11.5, 1.4)]


def corridor_and_offices() -> np.ndarray:
    """A 12 m corridor (y 0.4-2.4) with office A (x < 6.5) off it through a 1 m door at x 2.5-3.5, and office B
    (x > 6.5) reached only through A's side door (y 4.5-5.5)."""
    return walled(13.1, 8.0, [
        (0.4, 0.4, 12.7, 0.4), (0.4, 7.6, 12.7, 7.6), (0.4, 0.4, 0.4, 7.6), (12.7, 0.4, 12.7, 7.6),
        (0.4, 2.4, 2.5, 2.4), (3.5, 2.4, 12.7, 2.4), (6.5, 2.4, 6.5, 4.5), (6.5, 5.5, 6.5, 7.6),
        (2.0, 6.2, 3.0, 6.3), (9.5, 3.2, 9.6, 4.0), (11.0, 6.5, 12.0, 6.6),
    ])


def _layer(regions: dict[int, list[int]], looks: dict[int, dict[str, float]]) -> FactorGraphSemantics:
    cfg = SemmapConfig().semantics
    layer = FactorGraphSemantics(default_semantic_model(), appearance_correlation=cfg.appearance_correlation,
                                 appearance_outliers=cfg.appearance_outliers)
    for region, nodes in regions.items():
        for n in nodes:
            layer.add_node(n, region)
            layer.observe_builtin(n, "laser", looks[n])
    return layer


def test_an_office_in_one_region_with_a_stretch_of_corridor_stays_out_of_the_corridor() -> None:
    config = SemmapConfig(particles=ParticleConfig(count=2, seed=0))
    assert config.merge.hallway_gap_places is False
    events, t, truth = drive(corridor_and_offices(), PATH)
    mapper = SemanticGraphMapper(config).run(events)
    at = truth[np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)]
    corridor = [n for n in range(len(at)) if at[n, 1] < 2.3]
    office = [n for n in range(len(at)) if at[n, 1] > 2.5 and at[n, 0] < 6.4]
    stretch = [n for n in corridor if at[n, 0] < 4.5]  # the corridor's west end, outside A's door
    rest = [n for n in corridor if at[n, 0] >= 4.5]
    assert len(stretch) >= 4 and len(office) >= 4 and len(rest) >= 4
    p, evidence = mapper.ml_particle(), mapper.evidence

    def verdicts(room: list[int], room_look: dict[str, float]) -> tuple[bool, bool]:
        """(the whole-region rule, the per-side rule) on merging region 1 = ``room`` into region 0 = ``rest``."""
        regions = {0: rest, 1: room}
        layer = _layer(regions, {n: HALL for n in rest} | {n: room_look for n in room} | {n: ROOM for n in office})
        assert hallway_belief(layer, 0) > 0.8 > 0.2 > hallway_belief(layer, 1)
        share = region_covisibility(p, rest, room, evidence=evidence)
        whole = hallway_refused(layer, 0, 1, sizes=(len(rest), len(room)), gap=0.5, covisible=0.12,
                                share=lambda: share)
        return whole, place_refused(p, layer, regions, 0, 1, gap=0.5, covisible=0.12, evidence=evidence)

    # The stretch (read as corridor) and the office in one region: the whole region's belief is the office's and its
    # share the stretch's, so the whole-region rule lets the office into the corridor; per side, the office is kept.
    assert verdicts(stretch + office, HALL) == (False, True)
    assert verdicts(office, ROOM) == (True, True)  # the office alone: refused either way
    assert verdicts(stretch, ROOM) == (False, False)  # a stretch of corridor the laser reads as room: merges
