"""A synthetic 3-area drive with revisits is recovered exactly; settings are reproducible."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mapping.config import UrbanConfig
from mapping.urban.communities import Cancelled
from mapping.urban.evaluation import chunking_floor, per_area_accuracy
from mapping.urban.pipeline import run_communities
from mapping.urban.synthetic_route import simulate_route


@pytest.fixture(scope="module")
def route3(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("route3")
    r = simulate_route(root, rng=np.random.default_rng(0), n_frames=300, n_areas=3, width=320, height=240)
    assert 0.5 < r.miou < 0.8  # the segmenter-like noise is on
    return root


def test_three_areas_recovered_exactly(route3: Path) -> None:
    """Three communities, one per area, every visit (first and revisit) in its area's community;
    the only misplaced frames lie within half the temporal window (4 frames) of a visit boundary,
    where the window links the last frames of one street with the first of the next."""
    res = run_communities(route3, settings=UrbanConfig(workers=1))
    ev = res.evaluation
    assert ev is not None and res.n_communities == 3
    truth = [int(json.loads(x)["area"]) for x in (route3 / "truth.jsonl").read_text().splitlines()]
    comm = [res.communities[f"{i:06d}"] for i in range(len(truth))]
    matched = {int(a): c for a, c in ev["matched"].items()}  # type: ignore[union-attr]
    assert sorted(matched.values()) == [0, 1, 2]
    boundaries = [i for i in range(1, len(truth)) if truth[i] != truth[i - 1]]
    assert len(boundaries) == 5  # A B C, then the three areas again
    wrong = [i for i in range(len(truth)) if comm[i] != matched[truth[i]]]
    assert all(min(abs(i - b) for b in boundaries) <= 4 for i in wrong), wrong
    assert len(wrong) <= 3
    assert min(ev["per_area"].values()) >= 0.97  # type: ignore[union-attr]
    assert res.sweep is not None and sum(s.chosen for s in res.sweep) == 1


@pytest.fixture(scope="module")
def slots3(route3: Path):
    from mapping.urban.features import route_slots
    from mapping.urban.route import read_route

    route = read_route(route3)
    return route_slots(route, cfg=UrbanConfig(workers=1)), [route.truth[n] for n in route.names]  # type: ignore[index]


@pytest.mark.parametrize(
    "kw",
    [
        dict(algorithm="louvain", implementation="igraph", resolution=1.0),
        dict(algorithm="leiden", implementation="leidenalg", resolution=1.0),
        dict(graph="dense", resolution=1.0, descriptor="case1"),
        dict(similarity="sad", resolution=1.0),
        dict(similarity="jaccard", resolution=1.0, descriptor="case1"),
        dict(descriptor="case4", algorithm="louvain"),
    ],
)
def test_other_settings_also_recover_areas(slots3, kw: dict) -> None:
    from mapping.urban.descriptors import descriptors
    from mapping.urban.pipeline import cluster_descriptors

    slots, truth = slots3
    cfg = UrbanConfig(workers=1, **kw)
    part, sweep, graph = cluster_descriptors(descriptors(slots, case=cfg.descriptor), cfg=cfg)
    assert per_area_accuracy(truth, part.membership).mean >= 0.9
    assert graph.kind == cfg.graph and (sweep is None) == (cfg.resolution is not None)


def test_same_seed_same_partition_and_progress(route3: Path) -> None:
    seen: list[float] = []
    a = run_communities(route3, settings=UrbanConfig(workers=2, resolution=1.0, seed=3),
                        progress=lambda f, m: seen.append(f))  # fmt: skip
    b = run_communities(route3, settings=UrbanConfig(workers=1, resolution=1.0, seed=3))
    assert a.communities == b.communities and a.modularity == b.modularity
    assert seen[0] == 0.0 and seen[-1] == 1.0 and seen == sorted(seen)
    assert all(0.0 <= c <= 1.0 for c in a.confidence.values())  # type: ignore[union-attr]


def test_louvain_with_leidenalg_is_refused(route3: Path) -> None:
    with pytest.raises(ValueError, match="louvain runs with implementation='igraph'"):
        run_communities(route3, settings=UrbanConfig(workers=1, algorithm="louvain", implementation="leidenalg"))


def test_cancellation_hook_stops_the_job(route3: Path) -> None:
    with pytest.raises(Cancelled):
        run_communities(route3, settings=UrbanConfig(workers=1), should_cancel=lambda: True)


def test_hungarian_per_area_accuracy_and_floor() -> None:
    truth = [0] * 4 + [1] * 4 + [0] * 2
    pred = [5] * 4 + [7] * 3 + [5] * 3  # one frame of area 1 wrong
    acc = per_area_accuracy(truth, pred)
    assert acc.per_area == {0: 1.0, 1: 0.75} and acc.matched == {0: 5, 1: 7}
    assert per_area_accuracy([0, 0, 1, 1, 2], [0, 0, 0, 0, 0]).per_area == {0: 1.0, 1: 0.0, 2: 0.0}
    floor = chunking_floor(truth, 2)  # chunks [0..4] and [5..9]
    assert floor.per_area == {0: pytest.approx(4 / 6), 1: pytest.approx(3 / 4)}


def test_visit_schedule_visits_every_area_then_revisits_and_one_area_is_one_visit() -> None:
    from mapping.urban.synthetic_route import visit_schedule

    rng = np.random.default_rng(3)
    visits = visit_schedule(4, 400, rng)
    areas = [a for a, _ in visits]
    assert areas[:4] == [0, 1, 2, 3] and sorted(areas[4:]) == [0, 1, 2, 3]
    assert all(a != b for a, b in zip(areas, areas[1:]))  # a revisit never continues the visit before it
    assert sum(n for _, n in visits) >= 400
    # One area cannot be left and come back to (this used to loop forever).
    assert visit_schedule(1, 60, rng) == [(0, 60)]
    with pytest.raises(ValueError, match="at least 1"):
        visit_schedule(0, 60, rng)
