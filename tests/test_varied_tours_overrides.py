"""benchmarks.mapping.varied_tours' ``--set``: the overrides reach every mapping run, and the run without language
stays without language whatever they say (the ablation arm of the language gain)."""

from __future__ import annotations

from benchmarks.mapping.varied_tours import _map


def test_overrides_reach_the_mapper_and_language_stays_the_arms() -> None:
    overrides = {"language.egocentric_lag_m": 0.0, "language.enabled": True, "regions.visibility_margin": 0.5}
    without, _ = _map([], 1, 2, False, overrides)
    with_language, _ = _map([], 1, 2, True, overrides)
    assert without.config.language.enabled is False and with_language.config.language.enabled is True
    for mapper in (without, with_language):
        assert mapper.config.language.egocentric_lag_m == 0.0
        assert mapper.config.regions.visibility_margin == 0.5
        assert mapper.config.particles.count == 2 and mapper.config.particles.seed == 1
    default, _ = _map([], 1, 2, True)
    assert default.config.language.egocentric_lag_m == 3.0


def test_the_estimated_delay_option_is_resolved_from_the_tour_before_mapping() -> None:
    # nodes.odometry_delay_auto (part of issue 18's LEAD) needs the whole event stream first, as map_path does
    mapper, _ = _map([], 1, 2, False, {"nodes.odometry_delay_auto": True, "nodes.odometry_delay_s": 0.3})
    assert mapper.config.nodes.odometry_delay_auto is False
    assert mapper.config.nodes.odometry_delay_s == 0.0  # no scans: no full match scores, the estimate is 0
