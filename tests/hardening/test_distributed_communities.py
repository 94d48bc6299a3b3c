"""Community clustering on a real 2-worker Dask cluster equals the single-process pipeline, also as a server job."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from distributed import Client

from mapping.batch.communities import blocked_knn_graph, distributed_communities
from mapping.config import DistributedConfig, UrbanConfig
from mapping.urban.pipeline import run_communities
from mapping.urban.similarity import prepare
from mapping.urban.similarity_graph import knn_graph
from server.jobs import JobManager
from server.runners import DaskJobRunner, make_communities_job, runner_from_env
from server.store import Store


def clustered(n: int, d: int = 24, seed: int = 0) -> np.ndarray:
    """Frames drawn around 12 place centres along a route (revisits), non-negative like descriptors."""
    rng = np.random.default_rng(seed)
    centres = rng.random((12, d)) * 4
    place = (np.arange(n) // 40) % 12
    return np.abs(centres[place] + rng.normal(0, 0.3, (n, d))).astype(np.float32)


@pytest.mark.parametrize(("similarity", "exact_max"), [("l2", 20000), ("sad", 20000), ("l2", 500)])
def test_blocked_graph_equals_single_process_graph(cluster, similarity: str, exact_max: int) -> None:
    x = prepare(clustered(3000), similarity)  # type: ignore[arg-type]
    ref = knn_graph(x, similarity, k=10, window=4, exact_max=exact_max, seed=3)  # type: ignore[arg-type]
    with Client(cluster) as client:
        got = blocked_knn_graph(x, similarity, client=client, k=10, window=4, exact_max=exact_max, seed=3,  # type: ignore[arg-type]
                                block=700)  # fmt: skip
    assert got.n == ref.n and got.edges.shape == ref.edges.shape
    assert np.array_equal(got.edges, ref.edges)
    assert np.array_equal(got.weights, ref.weights)


@pytest.fixture(scope="module")
def route(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from mapping.urban.synthetic_route import simulate_route

    root = tmp_path_factory.mktemp("route") / "route"
    simulate_route(root, rng=np.random.default_rng(2), n_frames=180, n_areas=3, width=160, height=120)
    return root


CFG = UrbanConfig(resolution=1.0, n_seeds=2, seed=4, workers=1)


def test_distributed_communities_equal_run_communities(cluster, route: Path) -> None:
    ref = run_communities(route, settings=CFG)
    with Client(cluster) as client:
        got = distributed_communities(route, client=client, settings=CFG, chunk=40)
    assert got.communities == ref.communities
    assert got.modularity == ref.modularity and got.confidence == ref.confidence
    assert got.evaluation == ref.evaluation and ref.evaluation is not None


def test_communities_job_through_the_job_runner(cluster, route: Path, tmp_path: Path) -> None:
    """A ``communities`` job on DaskJobRunner (real SQLite store, the 2-worker cluster) ends done, same result."""
    ref = run_communities(route, settings=CFG)
    runner = DaskJobRunner(DistributedConfig(scheduler=cluster.scheduler_address))
    store = Store(tmp_path / "db.sqlite3", tmp_path / "blobs")
    manager = JobManager(store, runner)
    manager.register("communities", make_communities_job(runner))
    try:
        job = manager.create("communities", session=None, blob=None,
                             params={"route": str(route), "settings": CFG.model_dump(mode="json")})  # fmt: skip
        deadline = time.monotonic() + 120
        while (row := store.job(job)) is not None and row.state not in ("done", "failed", "cancelled"):
            assert time.monotonic() < deadline, row
            time.sleep(0.2)
        assert row is not None and row.state == "done", row.error
        assert row.progress == 1.0
        assert row.result["communities"] == ref.communities
        bad = manager.create("communities", session=None, blob=None, params={"route": str(tmp_path / "nowhere")})
        while (row := store.job(bad)) is not None and row.state not in ("done", "failed", "cancelled"):
            time.sleep(0.1)
        assert row is not None and row.state == "failed" and str(tmp_path / "nowhere") in (row.error or "")
    finally:
        manager.shutdown()
        store.close()


def test_runner_setting_is_checked() -> None:
    with pytest.raises(ValueError) as err:
        runner_from_env(env={"SEMMAP_JOB_RUNNER": "ray"})
    assert str(err.value) == "SEMMAP_JOB_RUNNER: 'ray' is not one of local, dask"
    local = runner_from_env(env={})
    assert type(local).__name__ == "LocalJobRunner"
    local.shutdown()
