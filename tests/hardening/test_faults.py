"""Faults tests/server/ does not already cover (it kills -9 between acknowledged batches and mid log upload).

- kill -9 while a batch of events is *in flight*: every acknowledged batch survives, and the in-flight
  one is either wholly applied or not at all (a batch is one transaction);
- kill -9 during a community job: after the restart the job ends ``done`` with the library's result,
  or ``failed`` with a reason — never stuck ``running``; and after the kill none of the server's child processes
  (feature pool, forkserver, resource tracker) is left (bounded polling, 30 s), so a restart gets the same port;
- a read-only or full data folder at start: the server exits non-zero with one line naming the folder.
"""

from __future__ import annotations

import io
import subprocess
import sys
import tarfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

import tests.server.service_helpers as sc
from tests.server.service_helpers import ROOT, TOKEN, ServerProcess, free_port


def _wait_job(c, job: str, timeout: float = 300) -> dict:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while True:
        row = c.get(f"/api/jobs/{job}").json()
        if row["state"] in ("done", "failed", "cancelled"):
            return row
        assert time.monotonic() < deadline, row
        time.sleep(0.1)


@pytest.mark.slow
def test_kill9_with_a_batch_in_flight_keeps_every_acknowledged_event(tmp_path: Path, tour_records: list[dict]) -> None:
    data = tmp_path / "data"
    first = ServerProcess(data)
    c = first.client()
    sid = c.post("/api/sessions", json={"particles": 3, "seed": 0}).json()["id"]
    acked = [0]
    sent = [0]
    killed = threading.Event()
    errors: list[BaseException] = []  # the poster's failures, re-raised here: an assert in a thread fails nothing

    def post() -> None:
        try:
            with first.client() as cc:
                i = 0
                while not killed.is_set() and i < len(tour_records):
                    sent[0] = i + 20
                    try:
                        r = cc.post(f"/api/sessions/{sid}/events", json={"seq": i, "events": tour_records[i : i + 20]})
                    except httpx.TransportError:
                        if killed.is_set():
                            return  # the server died under this request: not acknowledged
                        raise
                    assert r.status_code == 200, r.text
                    i = acked[0] = r.json()["next_seq"]
        except BaseException as exc:
            errors.append(exc)

    poster = threading.Thread(target=post)
    poster.start()
    deadline = time.monotonic() + 120
    while acked[0] < 200 and not errors:
        assert time.monotonic() < deadline and poster.is_alive(), "the poster stopped before 200 acknowledged events"
        time.sleep(0.01)
    killed.set()  # before the kill, so that the poster's next transport error is the expected one
    first.kill9()  # at an arbitrary moment of the stream, most likely mid-request
    poster.join(timeout=60)
    first.stop()
    if errors:
        raise errors[0]
    assert not poster.is_alive(), "the poster did not end after the kill"
    second = ServerProcess(data)
    try:
        got = second.client().get(f"/api/sessions/{sid}").json()["events"]
        assert got in (acked[0], min(sent[0], len(tour_records))), (got, acked[0], sent[0])
        assert got >= acked[0] >= 200
    finally:
        second.stop()


def _community_job_running(data: Path, root: Path, port: int | None = None) -> tuple[ServerProcess, str, list[int]]:
    """A server with a community job past its first progress report; also the server's child pids."""
    import psutil

    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        tar.add(root, arcname="route")
    server = _server(data, port)
    c = server.client()
    r = c.post("/api/jobs/communities", files={"file": ("route.tar.gz", buf.getvalue())},
               data={"algorithm": "louvain", "resolution": "1.0", "seed": "3"})  # fmt: skip
    assert r.status_code == 202, r.text
    job = r.json()["job"]
    deadline = time.monotonic() + 120
    while (row := c.get(f"/api/jobs/{job}").json())["state"] != "running" or row["progress"] <= 0.0:
        assert row["state"] not in ("done", "failed"), f"job ended before the kill: {row}"
        assert time.monotonic() < deadline, row
        time.sleep(0.05)
    children = [p.pid for p in psutil.Process(server.proc.pid).children(recursive=True)]
    return server, job, children


def _server(data: Path, port: int | None) -> ServerProcess:
    if port is None:
        return ServerProcess(data)

    # ServerProcess picks its port in __init__; a production restart reuses the same one.
    original = sc.free_port
    sc.free_port = lambda: port  # type: ignore[assignment]
    try:
        return ServerProcess(data)
    finally:
        sc.free_port = original


def _alive(pids: list[int]) -> list[int]:
    """The pids still running (not gone, not zombies)."""
    import psutil

    out = []
    for p in pids:
        try:
            if psutil.Process(p).status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


def _reap(pids: list[int]) -> list[int]:
    """Kill (by pid) whatever the killed server left running; returns the pids that were still alive."""
    import psutil

    alive = _alive(pids)
    for p in alive:
        try:
            psutil.Process(p).kill()
        except psutil.NoSuchProcess:
            pass
    return alive


@pytest.fixture(scope="module")
def route(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from mapping.urban.synthetic_route import simulate_route

    root = tmp_path_factory.mktemp("route") / "route"
    simulate_route(root, rng=np.random.default_rng(5), n_frames=600, n_areas=3, width=160, height=120)
    return root


@pytest.mark.slow
def test_kill9_during_a_community_job_resumes_or_fails_with_a_reason(tmp_path: Path, route: Path) -> None:
    from mapping.config import UrbanConfig
    from mapping.urban.pipeline import run_communities

    data = tmp_path / "data"
    first, job, children = _community_job_running(data, route)
    first.kill9()
    first.stop()
    time.sleep(2)
    _reap(children)
    second = ServerProcess(data)
    try:
        c = second.client()
        done = _wait_job(c, job)
        assert done["state"] in ("done", "failed"), done
        if done["state"] == "failed":
            assert done["error"], "a failed job names its reason"
        else:
            got = c.get(f"/api/jobs/{job}/result").json()
            want = run_communities(route, settings=UrbanConfig(algorithm="louvain", resolution=1.0, seed=3))
            assert got["communities"] == want.communities and got["modularity"] == want.modularity
    finally:
        second.stop()


@pytest.mark.slow
def test_kill9_during_a_community_job_leaves_nothing_holding_the_port(tmp_path: Path, route: Path) -> None:
    import psutil

    data = tmp_path / "data"
    first, _job, children = _community_job_running(data, route)
    port = first.port
    # The feature pool, its forkserver and the resource tracker run now; none of them has the listening socket.
    assert children, "the community job started no processes (nothing to check)"
    holders = [p for p in children if any(c.laddr.port == port for c in psutil.Process(p).net_connections("inet"))]
    assert not holders, f"processes {holders} hold the server's port {port}"
    first.kill9()
    first.stop()
    # Bounded polling, not a fixed wait: the guard ends them within 0.1 s here (docs/reliability.md); 30 s is a
    # bound a busy machine cannot miss, and a process that outlived it is reaped and named.
    deadline = time.monotonic() + 30
    while _alive(children) and time.monotonic() < deadline:
        time.sleep(0.1)
    orphans = _reap(children)
    assert not orphans, f"processes {orphans} of the killed server were still running 30 s after kill -9"
    _server(data, port).stop()


def _serve_on_tmpfs(tmp_path: Path, mount_opts: str, fill: bool) -> subprocess.CompletedProcess[str]:
    """``semmap serve`` with its data folder on a private tmpfs (own mount namespace: nothing else sees it)."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    fill_cmd = f"head -c 1048576 /dev/zero > {mnt}/fill 2>/dev/null; " if fill else ""
    script = (f"mount -t tmpfs -o {mount_opts} tmpfs {mnt} && {fill_cmd}"
              f"exec {sys.executable} -m mapping.cli serve --host 127.0.0.1 --port {free_port()} --data {mnt}/data")  # fmt: skip
    try:
        return subprocess.run(["unshare", "-m", "sh", "-c", script], cwd=ROOT, capture_output=True, text=True,
                              timeout=60, env={"PATH": "/usr/bin:/bin", "SEMMAP_TOKEN": TOKEN})  # fmt: skip
    except (FileNotFoundError, PermissionError):
        pytest.skip("needs unshare -m (a private mount namespace) to give the server a read-only/full folder")


def _check_clear(r: subprocess.CompletedProcess[str], folder: Path, words: str) -> None:
    if "mount:" in r.stderr and "permission denied" in r.stderr.lower():
        pytest.skip("tmpfs mounts are not permitted here")
    assert r.returncode != 0
    last = [ln for ln in (r.stdout + r.stderr).splitlines() if ln.strip()]
    problem = next(ln for ln in reversed(last) if str(folder) in ln or words in ln.lower())
    assert str(folder) in problem and words in problem.lower(), r.stderr[-2000:]


def test_read_only_data_folder_is_a_clear_error(tmp_path: Path) -> None:
    r = _serve_on_tmpfs(tmp_path, "ro,size=1m", fill=False)
    _check_clear(r, tmp_path / "mnt" / "data", "read-only")


def test_full_data_folder_is_a_clear_error(tmp_path: Path) -> None:
    r = _serve_on_tmpfs(tmp_path, "size=1m", fill=True)
    _check_clear(r, tmp_path / "mnt" / "data", "full")
