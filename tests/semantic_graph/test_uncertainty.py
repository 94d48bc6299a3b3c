"""mapping.uncertainty: marginals over all particles equal a brute force over the particles; hypotheses' diffs say
what their maps show; ``semmap map --hypotheses K --where LABEL`` writes and prints them."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mapping.config import ParticleConfig, SemmapConfig
from mapping.semantic_graph import SemanticGraphMapper
from mapping.semantic_map import SemanticMap
from mapping.uncertainty import topology_key
from one_room_tour import write_one_room_tour

ROOT = Path(__file__).resolve().parents[2]
DIGEST = "sha256:" + "0" * 64


@pytest.fixture(scope="module")
def tour(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_one_room_tour(tmp_path_factory)


@pytest.fixture(scope="module")
def mapper(tour: Path) -> SemanticGraphMapper:
    from mapping.pipeline import map_path

    base = SemmapConfig()
    cfg = base.model_copy(update={"particles": ParticleConfig(**{**base.particles.model_dump(), "count": 5, "seed": 0})})
    m, _ = map_path(tour, config=cfg)
    assert len({topology_key(p) for p in m.particles}) >= 2  # the particles disagree somewhere
    return m


def test_marginals_equal_brute_force(mapper: SemanticGraphMapper) -> None:
    belief = mapper.belief()
    w = [float(v) for v in mapper.weights()]
    n = len(mapper.nodes)
    for a, b in itertools.combinations(range(0, n, 3), 2):
        brute = sum(wi for p, wi in zip(mapper.particles, w) if p.topology.region_of[a] == p.topology.region_of[b])
        assert belief.same_region(a, b) == pytest.approx(brute, abs=1e-12)
    first, second = list(range(0, 5)), list(range(n - 5, n))
    brute = 0.0
    for p, wi in zip(mapper.particles, w):
        r = p.topology.region_of
        brute += wi * sum(r[x] == r[y] for x in first for y in second) / (len(first) * len(second))
    assert belief.same_place(first, second) == pytest.approx(brute, abs=1e-12)
    point = (float(mapper.particles[0].est[n // 2, 0]) + 0.3, float(mapper.particles[0].est[n // 2, 1]))
    for kind in ("category", "label"):
        at_node = getattr(belief, kind)(node=n // 2)
        at_point = getattr(belief, kind)(point=point)
        for name in at_node:
            by_node = by_point = 0.0
            for p, wi in zip(mapper.particles, w):
                sem = p.semantics
                names = sem.categories if kind == "category" else sem.labels
                dist = sem.category_distribution if kind == "category" else sem.label_distribution
                nearest = int(np.argmin(((p.est[:, :2] - np.asarray(point)) ** 2).sum(axis=1)))
                by_node += wi * float(dist(p.topology.region_of[n // 2])[names.index(name)])
                by_point += wi * float(dist(p.topology.region_of[nearest])[names.index(name)])
            assert at_node[name] == pytest.approx(by_node, abs=1e-12)
            assert at_point[name] == pytest.approx(by_point, abs=1e-12)
        assert sum(at_node.values()) == pytest.approx(1.0)
    with pytest.raises(ValueError, match=r"^b: 99999 is not a node"):
        belief.same_region(0, 99999)
    with pytest.raises(ValueError, match=r"^node, point: give exactly one"):
        belief.category()


def test_hypothesis_diffs_describe_their_maps(mapper: SemanticGraphMapper) -> None:
    hyps = mapper.belief().hypotheses(10, input_digest=DIGEST)
    assert len(hyps) >= 2 and sum(h.probability for h in hyps) <= 1 + 1e-9
    top = SemanticMap.from_dict(hyps[0].map)
    top_of = top.node_regions()
    top_sets = {frozenset(r.nodes) for r in top.regions}
    for h in hyps[1:]:
        doc = SemanticMap.from_dict(h.map)
        here_of = doc.node_regions()
        assert h.diff.regions_only_here == sorted(r.id for r in doc.regions if frozenset(r.nodes) not in top_sets)
        joined = [{"region": r.id, "top_regions": sorted({top_of[x] for x in r.nodes})} for r in doc.regions]
        assert h.diff.joined == [j for j in joined if len(j["top_regions"]) > 1]
        divided = [{"top_region": r.id, "regions": sorted({here_of[x] for x in r.nodes})} for r in top.regions]
        assert h.diff.divided == [d for d in divided if len(d["regions"]) > 1]
        assert h.diff.regions_only_here or h.diff.closures_only_here or h.diff.closures_only_in_top  # distinct
        # The map is the representative's: its particles are the hypothesis's, their weights conditioned on it.
        assert doc.particles[0].id == h.representative and sum(p.weight for p in doc.particles) == pytest.approx(1)


def test_cli_writes_hypotheses_and_answers_where(tour: Path, tmp_path: Path, mapper: SemanticGraphMapper) -> None:
    out = tmp_path / "map.json"
    done = subprocess.run(
        [sys.executable, "-m", "mapping.cli", "map", str(tour), "--particles", "5", "--seed", "0", "--out", str(out),
         "--hypotheses", "3", "--where", "lab"],
        cwd=ROOT, capture_output=True, text=True, timeout=600, check=True,
    )  # fmt: skip
    doc = json.loads((tmp_path / "map.hypotheses.json").read_text())
    expected = mapper.belief().hypotheses_document(3, input_digest=json.loads(out.read_text())["provenance"]["input"])
    assert doc == json.loads(json.dumps(expected))  # the CLI's run maps the same: the same hypotheses
    assert f"of {doc['distinct']} distinct maps" in done.stdout
    assert "'lab': no evidence (no utterance named it)" in done.stdout
