"""The language hook in the filter on a small simulated tour, and the `--no-language` ablation of `semmap map`."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from mapping.cli import app
from mapping.config import LanguageConfig, ParticleConfig, SemmapConfig
from mapping.pipeline import map_path


@pytest.fixture(scope="module")
def tour(small_tour: Callable[[int], Path]) -> Path:
    return small_tour(2)


def _config(enabled: bool) -> SemmapConfig:
    return SemmapConfig().model_copy(update={"particles": ParticleConfig(count=2),
                                             "language": LanguageConfig(enabled=enabled)})


def test_egocentric_utterances_reach_the_ml_particle_and_the_ablation_removes_them(tour: Path) -> None:
    lines = [json.loads(x) for x in (tour / "narration_truth.jsonl").read_text().splitlines()]
    ego = [ln for ln in lines if ln["kind"] == "egocentric"]
    assert ego, "the fixture tour must carry an egocentric utterance"
    with_lang, _ = map_path(tour, config=_config(True))
    without, _ = map_path(tour, config=_config(False))
    assert without.narration is None  # the ablation has no narration to ground anything
    heard = with_lang.narration.heard  # type: ignore[attr-defined]
    assert len(heard) == len(lines) == len(with_lang.utterances)
    for ln in ego:
        h = next(h for h in heard.values() if h.text == ln["text"])
        got = {}
        for name, mapper in (("with", with_lang), ("without", without)):
            p = mapper.ml_particle()
            k = p.semantics.labels.index(ln["referent_label"])
            got[name] = p.semantics.label_distribution(p.topology.region_of[h.node])
        assert int(np.argmax(got["with"])) == k
        assert got["with"][k] > got["without"][k] + 0.1


def test_semmap_map_no_language_flag(tour: Path, tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["map", str(tour), "--particles", "2", "--no-language", "--out",
                                   str(tmp_path / "m.json")])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "m.json").read_text())["regions"]


def test_finish_grounds_the_allocentric_utterances_again_on_the_final_map(tour: Path) -> None:
    lines = [json.loads(x) for x in (tour / "narration_truth.jsonl").read_text().splitlines()]
    assert any(ln["kind"] == "allocentric" for ln in lines), "the fixture tour must carry an allocentric utterance"
    mapper, _ = map_path(tour, config=_config(True))
    p = mapper.ml_particle()
    after_finish = {r: p.semantics.label_distribution(r) for r in p.topology.regions()}
    mapper.narration.reground(mapper.particles)  # type: ignore[attr-defined]
    # Already grounded on the final topology and poses: grounding once more changes nothing.
    for r, dist in after_finish.items():
        assert np.allclose(p.semantics.label_distribution(r), dist, atol=1e-9), r
