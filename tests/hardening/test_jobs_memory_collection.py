"""Memory, fairness and collection on a real server (issue 16, findings 3b, 6 and 9).

- a session import with a bad line deep inside fails naming that line, and the server's memory stays bounded
  while it streams (it used to parse every line first: 100 MB of lines cost +5 GB before the 422);
- a ``graph=dense`` community job of more frames than ``dense_max_frames`` is refused, naming ``graph`` and
  the count and pointing at ``knn``;
- paced replays (``speed`` > 0, asleep most of the time) do not hold the job threads other jobs wait for, and a
  cancel wakes their sleep, so they end ``cancelled`` long before their replay would have;
- blobs of failed jobs and deleted sessions, and folders of failed community jobs, are collected;
- a server killed -9 mid-upload or mid-extraction leaves nothing after its restart.
"""

from __future__ import annotations

import io
import json
import tarfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tests.server.service_helpers import ServerProcess


def _wait(c, job: str, states: tuple[str, ...] = ("done", "failed", "cancelled"), timeout: float = 300) -> dict:  # type: ignore[no-untyped-def]
    """Poll the job until its state is one of ``states`` (bounded: ``timeout`` s); returns its row."""
    deadline = time.monotonic() + timeout
    while True:
        row = c.get(f"/api/jobs/{job}").json()
        if row["state"] in states:
            return row
        assert time.monotonic() < deadline, f"job never reached {states}: {row}"
        time.sleep(0.1)


@pytest.fixture
def serve(tmp_path: Path) -> Iterator:  # type: ignore[type-arg]
    started: list[ServerProcess] = []

    def start(data: Path | None = None, **env: str) -> ServerProcess:
        s = ServerProcess(data or tmp_path / "data", env=env)
        started.append(s)
        return s

    yield start
    for s in started:
        s.stop()


@pytest.fixture(scope="module")
def tour_tgz(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """A one-room simulated tour as the ``.tar.gz`` a log upload takes."""
    from mapping.config import SimulationConfig
    from mapping.simulation.generated_floor import generated_floor
    from mapping.simulation.simulator import simulate_tour

    out = tmp_path_factory.mktemp("tour") / "tour"
    simulate_tour(generated_floor(seed=1), config=SimulationConfig(tour_rooms=1), rng=np.random.default_rng(1)).write(out)
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        tar.add(out / "tour.jsonl", arcname="tour/tour.jsonl")
    return buf.getvalue()


def _route_tgz(root: Path, n_frames: int) -> bytes:
    from mapping.urban.synthetic_route import simulate_route

    simulate_route(root, rng=np.random.default_rng(5), n_frames=n_frames, n_areas=2, width=64, height=48)
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        tar.add(root, arcname="route")
    return buf.getvalue()


# -- 3b: import -------------------------------------------------------------------------------------------
def test_import_with_a_bad_line_deep_inside_names_it_and_memory_stays_bounded(serve, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    import psutil

    server = serve()
    c = server.client()
    bad_line = 300_001
    export = tmp_path / "big.jsonl"
    with export.open("w") as fh:
        fh.write(json.dumps({"type": "semmap.session", "version": 1, "name": "big", "particles": 1}) + "\n")
        for i in range(2, 400_001):
            rec = {} if i == bad_line else {"type": "odometry", "t": i * 0.01, "x": i * 0.001, "y": 0.0, "theta": 0.0}
            fh.write(json.dumps(rec) + "\n")
    proc = psutil.Process(server.proc.pid)
    base = proc.memory_info().rss
    peak = [base]
    done = threading.Event()

    def sample() -> None:  # only reads psutil: nothing here can fail the test silently
        while not done.is_set():
            try:
                peak[0] = max(peak[0], proc.memory_info().rss)
            except psutil.Error:
                return
            time.sleep(0.02)

    sampler = threading.Thread(target=sample)
    sampler.start()
    try:
        with export.open("rb") as fh:
            r = c.post("/api/sessions/import", files={"file": ("big.jsonl", fh)}, timeout=600)
    finally:
        done.set()
        sampler.join()
    # 26 MB of lines: parsing them all before validating any cost +291 MiB here, streaming +4 MiB (one chunk
    # of records at a time); 100 MiB is a bound either way of that.
    grew = (peak[0] - base) / 2**20
    assert grew < 100, f"server RSS grew {grew:.0f} MiB during the import"
    assert r.status_code == 422, r.text
    assert r.json() == {"detail": f"file: big.jsonl:{bad_line}: type: missing"}
    # A failed import leaves nothing: no session, no records (a restart would find none to sweep either).
    assert c.get("/api/sessions").json() == []


# -- 3b: dense community graphs -----------------------------------------------------------------------------
def test_dense_graph_past_the_cap_is_refused_naming_graph_and_the_count(serve, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    server = serve(SEMMAP_DENSE_MAX_FRAMES="40")
    c = server.client()
    archive = _route_tgz(tmp_path / "route", 60)
    n = sum(1 for line in (tmp_path / "route" / "frames.jsonl").read_text().splitlines() if line.strip())
    assert n > 40
    r = c.post("/api/jobs/communities", files={"file": ("route.tar.gz", archive)}, data={"graph": "dense"})
    assert r.status_code == 202, r.text
    row = _wait(c, r.json()["job"])
    assert row["state"] == "failed", row
    assert row["error"] == f"graph: dense would build a {n} x {n} graph ({n} frames, more than dense_max_frames = 40); use graph=knn"


# -- 3b: fairness and cancel of paced replays ---------------------------------------------------------------
def _paced_jobs(c, n: int) -> list[str]:  # type: ignore[no-untyped-def]
    """``n`` simulated tours replayed at 0.001 tour seconds per second (days of wall time), each running."""
    jobs = []
    for _ in range(n):
        sid = c.post("/api/sessions", json={"particles": 1}).json()["id"]
        r = c.post(f"/api/sessions/{sid}/simulate", json={"seed": 1, "rooms": 1, "speed": 0.001})
        assert r.status_code == 202, r.text
        jobs.append(r.json()["job"])
    for job in jobs:
        _wait(c, job, states=("running", "done", "failed", "cancelled"))
    return jobs


def test_paced_replays_do_not_block_another_job(serve, tour_tgz: bytes) -> None:  # type: ignore[no-untyped-def]
    server = serve()  # job_workers = 2: as many paced replays as job threads
    c = server.client()
    paced = _paced_jobs(c, 2)
    sid = c.post("/api/sessions", json={"particles": 1}).json()["id"]
    r = c.post(f"/api/sessions/{sid}/log", files={"file": ("tour.tar.gz", tour_tgz)})
    assert r.status_code == 202, r.text
    other = _wait(c, r.json()["job"], timeout=600)
    assert other["state"] == "done", other
    # The order is the property: the upload finished while both paced replays were still replaying.
    assert [c.get(f"/api/jobs/{j}").json()["state"] for j in paced] == ["running", "running"]
    for j in paced:
        c.delete(f"/api/jobs/{j}")


def test_cancel_of_a_paced_replay_ends_it_at_once(serve, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    server = serve()
    c = server.client()
    (job,) = _paced_jobs(c, 1)
    session = c.get(f"/api/jobs/{job}").json()["session"]
    # The job simulates the tour first (it checks the cancel flag after that); the replay, and its first sleep,
    # start once the tour is stored as a blob.
    deadline = time.monotonic() + 300
    while not any((tmp_path / "data" / "blobs").glob("*.jsonl")):
        assert time.monotonic() < deadline, c.get(f"/api/jobs/{job}").json()
        time.sleep(0.05)
    assert c.delete(f"/api/jobs/{job}").status_code == 200
    # The replay needs days of wall time; asleep between two events it used to finish that sleep (0.2 tour s
    # = 200 s) before it looked at the cancel flag. Now the sleep waits on the flag.
    row = _wait(c, job, timeout=60)
    assert row["state"] == "cancelled", row
    assert row["progress"] < 0.5, row
    events = c.get(f"/api/sessions/{session}").json()["events"]
    time.sleep(1.0)  # nothing more is appended after the cancel
    assert c.get(f"/api/sessions/{session}").json()["events"] == events


# -- 6: collection ------------------------------------------------------------------------------------------
def _png(colour: tuple[int, int, int]) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (4, 3), colour).save(buf, format="PNG")
    return buf.getvalue()


def test_blobs_of_deleted_sessions_and_failed_jobs_are_collected(serve, tmp_path: Path, tour_tgz: bytes) -> None:  # type: ignore[no-untyped-def]
    server = serve()
    c = server.client()
    blobs = tmp_path / "data" / "blobs"

    # A session with a posted image its events name, and a replayed log (its blob is the map's provenance).
    gone = c.post("/api/sessions", json={"particles": 1}).json()["id"]
    image = c.post(f"/api/sessions/{gone}/images", files={"file": ("cam.png", _png((10, 20, 30)))}).json()["file"]
    assert c.post(f"/api/sessions/{gone}/events", json={"seq": 0, "events": [{"t": 0, "type": "image", "file": image}]}).status_code == 200
    log_job = c.post(f"/api/sessions/{gone}/log", files={"file": ("tour.tar.gz", tour_tgz)}).json()["job"]
    assert _wait(c, log_job)["state"] == "done"
    log_blob = {p.name for p in blobs.iterdir()} - {image}
    assert len(log_blob) == 1

    # A session that stays, with an image posted for an event not sent yet: both blobs stay.
    kept = c.post("/api/sessions", json={"particles": 1}).json()["id"]
    pending = c.post(f"/api/sessions/{kept}/images", files={"file": ("other.png", _png((200, 20, 30)))}).json()["file"]

    # A log that fails, and a community job that fails after making its result folder.
    bad = c.post(f"/api/sessions/{kept}/log", files={"file": ("bad.jsonl", b'{"type": "odometry", "t": 0}\n')}).json()["job"]
    failed = _wait(c, bad)
    assert failed["state"] == "failed", failed
    route = c.post("/api/jobs/communities", files={"file": ("route.tar.gz", b"not a tar archive at all")}).json()["job"]
    assert _wait(c, route)["state"] == "failed"

    assert c.delete(f"/api/sessions/{gone}").status_code == 204
    # Collection runs after each job ends and after the delete: only the pending image is left.
    assert sorted(p.name for p in blobs.iterdir()) == [pending]
    assert not (tmp_path / "data" / "jobs").exists() or not any((tmp_path / "data" / "jobs").iterdir())
    assert c.get(f"/api/sessions/{kept}").status_code == 200


# -- 9: kill -9 mid-upload and mid-extraction ---------------------------------------------------------------
def _big_tour_tar(path: Path, tour_tgz: bytes, mib: int) -> Path:
    """An uncompressed tar: ``mib`` MiB of random bytes, then the tour (so extraction takes a while)."""
    tour = tarfile.open(fileobj=io.BytesIO(tour_tgz), mode="r:gz")
    member = tour.getmember("tour/tour.jsonl")
    with tarfile.open(path, "w") as tar:
        info = tarfile.TarInfo("tour/padding.bin")
        info.size = mib << 20
        rng = np.random.default_rng(0)
        tar.addfile(info, io.BytesIO(rng.bytes(info.size)))
        tar.addfile(member, tour.extractfile(member))
    return path


def _kill_when(server: ServerProcess, seen, timeout: float = 300) -> None:  # type: ignore[no-untyped-def]
    """kill -9 the server as soon as ``seen()`` is true (polled every 10 ms, bounded)."""
    deadline = time.monotonic() + timeout
    while not seen():
        assert time.monotonic() < deadline, "the moment to kill never came"
        assert server.proc.poll() is None, server.log_text()
        time.sleep(0.01)
    server.kill9()
    server.stop()


def _post_in_background(server: ServerProcess, path: str, files: dict) -> threading.Thread:  # type: ignore[type-arg]
    def post() -> None:  # the server dies under this request: its outcome is not looked at
        try:
            with server.client() as c:
                c.post(path, files=files, timeout=600)
        except Exception:  # noqa: BLE001
            pass

    t = threading.Thread(target=post, daemon=True)
    t.start()
    return t


@pytest.mark.slow
def test_kill9_mid_upload_and_mid_extraction_leaves_nothing_after_restart(serve, tmp_path: Path, tour_tgz: bytes) -> None:  # type: ignore[no-untyped-def]
    data = tmp_path / "data"
    tmpdir = tmp_path / "system-tmp"  # the server's TMPDIR: where temporary folders went before data/tmp/
    tmpdir.mkdir()
    env = {"TMPDIR": str(tmpdir)}
    archive = _big_tour_tar(tmp_path / "tour.tar", tour_tgz, 400)
    blobs = data / "blobs"

    def leftovers() -> list[str]:
        found = [p for p in blobs.glob(".upload-*")] if blobs.is_dir() else []
        found += [p for p in tmpdir.rglob("padding.bin")] + [p for p in (data / "tmp").rglob("*")]
        return sorted(str(p) for p in found)

    # 1. Killed while the upload is copied into blobs/ (the request body before it is spooled by Starlette to an
    #    unlinked temporary file, which the kernel frees with the process: nothing of it can stay behind).
    first = serve(data, **env)
    sid = first.client().post("/api/sessions", json={"particles": 1}).json()["id"]
    with archive.open("rb") as fh:
        poster = _post_in_background(first, f"/api/sessions/{sid}/log", {"file": ("tour.tar", fh)})
        _kill_when(first, lambda: any(blobs.glob(".upload-*")))
        poster.join(timeout=60)
    second = serve(data, **env)
    assert leftovers() == []
    c = second.client()
    assert c.get("/api/jobs").json() == []  # the upload was never acknowledged: no job

    # 2. Killed while the log job extracts the archive.
    with archive.open("rb") as fh:
        job = c.post(f"/api/sessions/{sid}/log", files={"file": ("tour.tar", fh)}, timeout=600).json()["job"]
    _kill_when(second, lambda: any(tmpdir.rglob("padding.bin")) or any((data / "tmp").rglob("padding.bin")))
    third = serve(data, **env)
    c = third.client()
    # The restart resumes the job (it extracts again, into a fresh folder it removes when it ends).
    assert _wait(c, job, timeout=600)["state"] == "done"
    assert leftovers() == []
