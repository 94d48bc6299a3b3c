"""closures.spatial_ambiguity_nodes (issue 18): in a long featureless corridor the naive closure of a return pass is
the submap slid along the corridor's axis (it fits as well as the true pose); the ambiguity test refuses such a
long spatial-prior closure, while one whose place has structure passes."""

from __future__ import annotations

import numpy as np
from loop_worlds import Grid
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.closure_submaps import SubmapVerifier
from mapping.filter.spatial_ambiguity import ambiguous_spatial
from mapping.geometry import between, compose
from mapping.semantic_graph import SemanticGraphMapper

LENGTH = 40.0  # metres of corridor, 2 m wide; the laser sees 8 m, so its middle shows two bare walls
PATH = [(2.0, 2.0), (5.0, 2.0), (3.0, 4.5), (3.0, 6.5), (LENGTH - 1.0, 6.5), (3.0, 6.5), (3.0, 4.5), (5.0, 2.0)]


def _corridor() -> np.ndarray:
    """A 40 m corridor (y 5.5-7.5) with a furnished room at its start (x 0.5-6.5, y 0.5-5.5, door in its top wall)
    and nothing else along it: the tour starts in the room, walks to the corridor's end and back into the room."""
    g = Grid(LENGTH + 1.0, 8.5)
    g.room(0.5, 0.5)
    g.walls((0.5, 7.5, LENGTH + 0.5, 7.5), (6.5, 5.5, LENGTH + 0.5, 5.5), (0.5, 5.5, 0.5, 7.5),
            (LENGTH + 0.5, 5.5, LENGTH + 0.5, 7.5))
    return g.occ


def test_a_slide_along_a_featureless_corridor_is_refused_and_a_structured_return_passes() -> None:
    events, t, truth = drive(_corridor(), PATH, speed=1.0, max_range=8.0)
    cfg = SemmapConfig(particles=ParticleConfig(count=1, seed=0)).with_overrides({"nodes.register_consecutive": False})
    mapper = SemanticGraphMapper(cfg).run(events)
    at = truth[np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)]
    verifier = SubmapVerifier(cfg, mapper.evidence.store)
    corridor = at[:, 1] > 6.0
    out = [n for n in np.flatnonzero(corridor) if abs(at[n, 2]) < 0.01]  # the outbound pass, heading along +x
    back = [n for n in np.flatnonzero(corridor) if abs(at[n, 2]) > 3.1]  # the return pass

    def nearest(nodes: list[int], x: float) -> int:
        return min(nodes, key=lambda n: abs(at[n, 0] - x))

    a, b = nearest(out, LENGTH / 2), nearest(back, LENGTH / 2)  # the middle of the corridor, both passes
    true = between(at[a], at[b])
    slide = compose(np.array([3.0, 0.0, 0.0]), true)  # node b placed 3 m further along the corridor
    peak_true, _ = verifier.ambiguity(a, b, true, 2.0)
    peak_slide, second = verifier.ambiguity(a, b, slide, 2.0)
    assert peak_slide >= 0.95 * peak_true  # the trap: the slide fits as well as the truth (the naive closure)
    assert second >= 0.9 * peak_slide
    room = [n for n in range(len(at)) if at[n, 1] < 3.0]
    c, d = room[0], room[-1]  # the return into the furnished room
    assert b - a >= 30 and d - c >= 30
    converged = [(1, a, b, slide), (2, c, d, between(at[c], at[d]))]
    sources = {1: "spatial", 2: "spatial"}
    windows = {1: (2.0, 0.3), 2: (2.0, 0.3)}
    refused = ambiguous_spatial(verifier, converged, sources, windows, min_nodes=30, ratio=cfg.closures.ambiguity_ratio)
    assert list(refused) == [0]
    # an appearance proposal is the place tests' to judge, and a short match is left alone
    assert not ambiguous_spatial(verifier, converged[:1], {1: "place"}, windows, min_nodes=30, ratio=0.9)
    assert not ambiguous_spatial(verifier, converged[:1], sources, windows, min_nodes=b - a + 1, ratio=0.9)


def test_off_by_default() -> None:
    assert SemmapConfig().closures.spatial_ambiguity_nodes is None
