"""``benchmarks.language.common.observed_map`` (the language diagnostics' observed run) resolves
``nodes.odometry_delay_auto`` from the whole tour first, as ``mapping.pipeline.map_path`` does, so issue 18's
options (which include it) can be diagnosed: the observed run maps what ``map_path`` maps."""

from __future__ import annotations

from benchmarks.language.common import observed_map
from mapping.config import SemmapConfig
from mapping.pipeline import map_path
from mapping.semantic_graph import SemanticGraphMapper
from mapping.trace import MapperEvent, NodeAdded


class _NodeCounter:
    """A watcher counting the nodes it sees added."""

    def __init__(self) -> None:
        self.mapper: SemanticGraphMapper | None = None
        self.nodes = 0

    def __call__(self, event: MapperEvent) -> None:
        self.nodes += isinstance(event, NodeAdded)


def test_observed_map_resolves_the_auto_delay_like_map_path(small_tour) -> None:  # type: ignore[no-untyped-def]
    tour = small_tour(1)
    cfg = SemmapConfig().with_overrides({"nodes.odometry_delay_auto": True, "particles.count": 2})
    watcher = _NodeCounter()
    observed, _ = observed_map(tour, cfg, watcher)
    reference, _ = map_path(tour, config=cfg)
    assert not observed.config.nodes.odometry_delay_auto
    assert observed.config.nodes.odometry_delay_s == reference.config.nodes.odometry_delay_s
    assert watcher.nodes == len(reference.nodes) > 0
    assert [p.topology.region_of for p in observed.particles] == [p.topology.region_of for p in reference.particles]
