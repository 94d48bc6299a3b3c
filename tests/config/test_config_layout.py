"""The config's sections follow Algorithm 1, and every key of the layout before (``topology.*``, ``bisection.*``)
still loads, at its new place, by every route: a config file or dict, ``--set`` options, the config exported in a
semantic map written before the regrouping (tests/config/data, written by the code of that layout)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from benchmarks.cli import config_overrides
from benchmarks.mapping.quality import make_config
from mapping.config import SemmapConfig, SimulationConfig, load_config
from mapping.config_legacy import LEGACY_KEYS, REMOVED_KEYS
from mapping.semantic_map import read_map

DATA = Path(__file__).parent / "data"
DOCS = Path(__file__).resolve().parents[2] / "docs" / "config.md"

#: The non-default values the old-layout map was written with (data/map_old_layout.json) and where they live now.
MAP_VALUES = {
    "place_recognition.enabled": True, "closures.pcm_chi2": 11.3, "merge.door_refusal": True, "edges.gamma": 0.25,
    "search_window.xy_max": 3.5, "robust_backend.chi2": 12.0, "regions.alpha": 80.0, "regions.door_alpha": 10.0,
    "regions.open_alpha": 1000.0, "doorways.width": 1.2,
}  # fmt: skip


def value(cfg: SemmapConfig, key: str) -> object:
    section, name = key.split(".")
    return getattr(getattr(cfg, section), name)


def test_the_sections_run_in_the_order_of_algorithm_1() -> None:
    steps = ["particles", "nodes", "scan_match", "regions", "doorways", "edges", "place_recognition", "search_window",
             "region_match", "closures", "merge", "pose_graph", "robust_backend", "semantics", "language", "weights"]
    assert list(SemmapConfig.model_fields)[: len(steps)] == steps


def test_every_old_key_has_a_new_place() -> None:
    """The table names existing fields, one old key each; the old layout's full dump (every field, written by the
    code of that layout) loads as today's defaults, so no old key is missing from the table."""
    for old, new in LEGACY_KEYS.items():
        section, name = new.split(".")
        assert name in type(getattr(SemmapConfig(), section)).model_fields, f"{old} -> {new}: no such field"
    assert len(set(LEGACY_KEYS.values())) == len(LEGACY_KEYS)
    old_defaults = json.loads((DATA / "config_old_layout_defaults.json").read_text())
    assert {"topology", "bisection"} <= set(old_defaults)
    assert SemmapConfig.model_validate(old_defaults) == SemmapConfig()


def test_a_config_file_with_old_keys_loads_at_the_new_places(tmp_path: Path) -> None:
    old = {"topology": {"closure_pcm_chi2": 9.5, "place_recognition": True, "register_consecutive": False,
                        "refresh_every": 10, "window_covariance": "summed"},
           "bisection": {"door_alpha": 10.0, "door_width": 1.1}, "particles": {"count": 3}}  # fmt: skip
    (tmp_path / "old.json").write_text(json.dumps(old))
    (tmp_path / "old.yaml").write_text("topology:\n  closure_pcm_chi2: 9.5\n  place_recognition: true\n"
                                       "  register_consecutive: false\n  refresh_every: 10\n"
                                       "bisection: {door_alpha: 10.0, door_width: 1.1}\nparticles: {count: 3}\n")
    for cfg in (load_config(tmp_path / "old.json"), load_config(tmp_path / "old.yaml"), SemmapConfig(**old)):
        assert (cfg.closures.pcm_chi2, cfg.place_recognition.enabled) == (9.5, True)
        assert cfg.nodes.register_consecutive is False
        assert (cfg.pose_graph.refresh_every, cfg.regions.door_alpha, cfg.doorways.width) == (10, 10.0, 1.1)
        assert cfg.particles.count == 3 and cfg.regions.alpha == 100.0  # the rest keeps its defaults
        assert "topology" not in cfg.model_dump() and "bisection" not in cfg.model_dump()


def test_set_options_with_old_and_new_keys() -> None:
    """``--set`` of the benchmarks (quality, slam_relations, topology/room diagnostics): a results file's command
    written with the old keys runs the same configuration as one written with the new keys."""
    old = config_overrides(["topology.closure_submap_fitness=0.5", "bisection.similarity=points",
                            "topology.robust_backend=gnc", "topology.search_grow_xy_max=12"])
    new = config_overrides(["closures.submap_fitness=0.5", "regions.similarity=points",
                            "robust_backend.method=gnc", "search_window.grow_xy_max=12"])
    assert make_config("none", 3, 1, old) == make_config("none", 3, 1, new)
    cfg = make_config("none", 3, 1, old)
    assert (cfg.closures.submap_fitness, cfg.regions.similarity, cfg.robust_backend.method) == (0.5, "points", "gnc")
    assert cfg.search_window.grow_xy_max == 12.0 and cfg.particles.count == 3
    assert make_config("fixed", 3, 1).regions.baseline == "fixed"


@pytest.mark.parametrize(("item", "message"), [
    ("topology.window_covariance=relative", "topology.window_covariance: removed; only 'summed'"),
    ("topology.no_such_field=1", "topology.no_such_field: not a config key"),
    ("edges.no_such_field=1", "edges.no_such_field"),
    ("gamma=0.3", "gamma: expected SECTION.FIELD"),
])  # fmt: skip
def test_a_bad_key_is_named(item: str, message: str) -> None:
    with pytest.raises(SystemExit, match=re.escape(message)):
        config_overrides([item])


def test_a_key_given_both_ways_is_refused() -> None:
    with pytest.raises(ValueError, match=re.escape("edges.gamma: given twice (also as the old key topology.gamma)")):
        SemmapConfig.model_validate({"topology": {"gamma": 0.2}, "edges": {"gamma": 0.3}})


def test_a_map_written_before_the_regrouping_reads_back() -> None:
    """The config a semantic map exported in the old layout (``provenance.config``) is a valid config today,
    with the values it was written with."""
    doc = read_map(DATA / "map_old_layout.json")
    assert "topology" in doc.provenance.config
    cfg = SemmapConfig.model_validate(doc.provenance.config)
    assert {k: value(cfg, k) for k in MAP_VALUES} == MAP_VALUES
    assert (cfg.particles.count, cfg.pose_graph.relinearize_threshold) == (1, 0.03)


def test_semmap_map_with_an_old_config_file_exports_the_new_layout(tmp_path: Path) -> None:
    """``semmap map --config OLD`` runs with the old keys' values and writes them at their new places."""
    from mapping.cli import app
    from mapping.simulation.generated_floor import generated_floor
    from mapping.simulation.simulator import simulate_tour

    tour = tmp_path / "tour"
    sim = SimulationConfig(tour_rooms=1, max_tour_length=25.0)
    simulate_tour(generated_floor(seed=1), config=sim, rng=np.random.default_rng(1)).write(tour)
    config = read_map(DATA / "map_old_layout.json").provenance.config
    (tmp_path / "old.json").write_text(json.dumps(config))
    out = tmp_path / "map.json"
    result = CliRunner().invoke(app, ["map", str(tour), "--particles", "1", "--config", str(tmp_path / "old.json"),
                                      "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    exported = read_map(out).provenance.config
    assert "topology" not in exported and "bisection" not in exported
    cfg = SemmapConfig.model_validate(exported)
    assert {k: value(cfg, k) for k in MAP_VALUES} == MAP_VALUES


def test_the_docs_list_the_old_keys() -> None:
    """docs/config.md's table of old keys is the code's table (:mod:`mapping.config_legacy`)."""
    rows = dict(re.findall(r"^\| `([a-z_]+\.[a-z_0-9]+)` \| `([a-z_]+\.[a-z_0-9]+)` \|", DOCS.read_text(), re.M))
    removed = set(re.findall(r"^\| `([a-z_]+\.[a-z_0-9]+)` \| removed", DOCS.read_text(), re.M))
    assert rows == LEGACY_KEYS
    assert removed == set(REMOVED_KEYS)
