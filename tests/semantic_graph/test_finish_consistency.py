"""closures.finish_graph_chi2 (issue 18): a finish-round match must agree with the particle's pose graph before the
round, so a look-alike 3 m along the corridor from a place the particle's closures already tied is refused while the
true closure passes."""

from __future__ import annotations

import numpy as np
from loop_worlds import ring_corridor
from two_room_world import drive

from mapping.config import ParticleConfig, SemmapConfig
from mapping.filter.finish_consistency import graph_chi2, graph_refuted
from mapping.geometry import between, compose
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import ClosureRefused, EventLog

RING_PATH = [(4.0, 1.5), (1.5, 1.5), (1.5, 13.5), (19.5, 13.5), (19.5, 1.5), (1.5, 1.5), (1.5, 6.0)]
CLOSURE_COV = np.diag([0.1, 0.1, 0.035]) ** 2  # a region-edge constraint at the covariance floor


def _ring(options: dict[str, object], log: EventLog | None = None) -> tuple[SemanticGraphMapper, np.ndarray]:
    """The ring corridor on true odometry, fed up to (not including) finish (whose round closes the loop). Returns
    the mapper and the nodes' true poses."""
    events, t, truth = drive(ring_corridor(), RING_PATH)
    cfg = SemmapConfig(particles=ParticleConfig(count=2, seed=0)).with_overrides(
        {"nodes.register_consecutive": False, **options})
    mapper = SemanticGraphMapper(cfg, observers=[log] if log is not None else [])
    for ev in events:
        mapper.push(ev)
    return mapper, truth[np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)]


def test_a_look_alike_along_the_corridor_is_refused_and_the_true_closure_passes() -> None:
    mapper, at = _ring({})
    mapper.finish()
    p = mapper.ml_particle()
    assert any(r.kind == "constraint" and abs(r.keys[0] - r.keys[1]) > 30 for r in p.poses.factors)  # loop closed
    last = len(mapper.nodes) - 1
    # One more match of the last node (back in the first corridor) against node 3 of the first pass, which the
    # particle's closure already ties: the truth, and the same pose 3 m along the corridor (its heading right), as
    # the real logs' look-alike (benchmarks/results/notes/issue18-loops.md, "the finish round against the graph").
    true = between(at[3], at[last])
    along = compose(true, np.array([3.0, 0.0, 0.0]))
    pairs = [(3, last), (3, last)]
    rel = p.poses.relative_covariances(pairs)
    chi = [graph_chi2(p.est, 3, last, z, c, CLOSURE_COV) for z, c in zip((true, along), rel)]
    assert chi[0] < 16.3 < 100.0 < chi[1]
    refused = graph_refuted(p.est, pairs, [true, along], [CLOSURE_COV] * 2, rel, 16.3)
    assert [k for k, _ in refused] == [1]
    assert refused[0][1] == chi[1]


def test_off_by_default_and_on_the_ring_refuses_no_true_closure() -> None:
    """Off (the default) nothing is refused; on, the ring's finish round (every closure true) refuses none and the
    map is the one the option off makes."""
    assert SemmapConfig().closures.finish_graph_chi2 is None
    maps = []
    for on in (False, True):
        log = EventLog()
        mapper, _ = _ring({"closures.finish_graph_chi2": 16.3} if on else {}, log)
        mapper.finish()
        assert not [e for e in log.events if isinstance(e, ClosureRefused)]
        maps.append(mapper.ml_particle().est)
    assert np.array_equal(maps[0], maps[1])
