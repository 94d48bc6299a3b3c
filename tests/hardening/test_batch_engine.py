"""``semmap map-batch`` on Dask distributed gives exactly the maps of single-process ``semmap map``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from distributed import Client

from mapping.batch import map_batch, tour_inputs
from mapping.batch.engine import LOOPBACK_HTTP, engine_client
from mapping.config import ParticleConfig, SemmapConfig
from tests.hardening.conftest import semmap


@pytest.fixture(scope="module")
def single_maps(tours: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """``semmap map TOUR --particles 3 --seed 0`` per tour: the reference bytes."""
    out = tmp_path_factory.mktemp("single")
    maps = {}
    for tour in sorted(tours.iterdir()):
        semmap("map", str(tour), "--particles", "3", "--seed", "0", "--out", str(out / f"{tour.name}.json"))
        maps[tour.name] = (out / f"{tour.name}.json").read_text()
    return maps


def test_map_batch_local_two_workers_equals_semmap_map(tours: Path, single_maps: dict[str, str], tmp_path: Path) -> None:
    r = semmap("map-batch", str(tours), "--workers", "2", "--particles", "3", "--seed", "0", "--out", str(tmp_path))
    assert "3/3 tours mapped on 2 workers" in r.stdout
    for name, text in single_maps.items():
        assert json.loads((tmp_path / f"{name}.json").read_text()) == json.loads(text), name


def test_map_batch_on_existing_scheduler(tours: Path, single_maps: dict[str, str], cluster, tmp_path: Path) -> None:
    """``--scheduler`` is the one setting that points the command at a cluster it did not start."""
    r = semmap("map-batch", str(tours), "--scheduler", cluster.scheduler_address, "--particles", "3",
               "--out", str(tmp_path))  # fmt: skip
    assert "3/3 tours mapped on 2 workers" in r.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{n}.json" for n in sorted(single_maps)]
    for name, text in single_maps.items():
        assert json.loads((tmp_path / f"{name}.json").read_text()) == json.loads(text), name


def test_one_and_two_workers_give_equal_maps_and_use_both(tours: Path, cluster, tmp_path: Path) -> None:
    cfg = SemmapConfig(particles=ParticleConfig(count=2, seed=4))
    inputs = tour_inputs([tours])
    with Client(cluster) as client:
        two = map_batch(inputs, tmp_path / "two", client=client, config=cfg)
    assert len({r.worker for r in two}) == 2, "both workers should have taken a tour"
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None,
                      scheduler_kwargs=LOOPBACK_HTTP) as c1, Client(c1) as cl1:
        one = map_batch(inputs, tmp_path / "one", client=cl1, config=cfg)
    assert [r.error for r in one + two] == [None] * 6
    for r1, r2 in zip(one, two):
        assert Path(r1.output).read_text() == Path(r2.output).read_text()  # type: ignore[arg-type]


def test_bad_tour_fails_alone_with_its_error(tours: Path, cluster, tmp_path: Path) -> None:
    bad = tmp_path / "in" / "broken"
    bad.mkdir(parents=True)
    (bad / "tour.jsonl").write_text("{not json\n")
    with Client(cluster) as client:
        res = map_batch([bad, *tour_inputs([tours])], tmp_path / "out", client=client,
                        config=SemmapConfig(particles=ParticleConfig(count=2)))  # fmt: skip
    assert res[0].output is None
    assert res[0].error == f"{bad / 'tour.jsonl'}:1: not valid JSON (Expecting property name enclosed in double quotes at column 2)"
    assert [r.error for r in res[1:]] == [None] * 3
    r = semmap("map-batch", str(bad), "--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "o2"),
               check=False)  # fmt: skip
    assert r.returncode == 1
    assert f"FAILED {bad}: {res[0].error}" in r.stderr
    assert "0/1 tours mapped" in r.stdout


def test_duplicate_output_names_are_refused(tours: Path, tmp_path: Path) -> None:
    other = tmp_path / "t00"
    other.mkdir()
    (other / "tour.jsonl").write_text((tours / "t00" / "tour.jsonl").read_text())
    r = semmap("map-batch", str(tours / "t00"), str(other), "--workers", "1", "--out", str(tmp_path / "o"), check=False)
    assert r.returncode == 1
    assert f"two inputs would both write {tmp_path / 'o' / 't00.json'}" in r.stderr


def test_local_engine_binds_no_fixed_port(cluster) -> None:
    """The engine's own cluster asks for a free loopback HTTP port: with another cluster (the fixture) and a
    listener on the scheduler's default 8787, it starts without the 'Port 8787 is already in use' warning."""
    import socket
    import warnings

    from mapping.config import DistributedConfig

    holder = socket.socket()
    try:
        holder.bind(("127.0.0.1", 8787))
        holder.listen()
    except OSError:
        pass  # 8787 is already taken by something else: the condition under test holds anyway
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with engine_client(DistributedConfig(workers=1)) as client:
                assert client.submit(sum, [1, 2]).result(timeout=600) == 3
                http = client.run_on_scheduler(lambda dask_scheduler: dask_scheduler.http_server.port)
    finally:
        holder.close()
    assert [str(w.message) for w in caught if "already in use" in str(w.message)] == []
    assert http != 8787
