"""``POST /api/jobs/communities`` with ``path``: a route under the server's data root, read in place.

A real ``semmap serve`` whose ``$SEMMAP_DATA`` is a temporary folder: a path job gives the upload's
result, every refused path is a 422 naming ``path`` (or ``file``), a malformed route fails exactly as
its upload does, and a path job left queued by kill -9 runs after the restart.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tarfile
from pathlib import Path

import httpx
import numpy as np
import pytest
from service_helpers import occupy_job_threads, route_archive, wait_for_job

SETTINGS = {"algorithm": "louvain", "resolution": "1.0", "seed": "3"}


def _simulate(root: Path, *, seed: int = 0, n_frames: int = 120) -> Path:
    from mapping.urban.synthetic_route import simulate_route

    simulate_route(root, rng=np.random.default_rng(seed), n_frames=n_frames, n_areas=3, width=160, height=120)
    return root


def _records(root: Path) -> list[dict]:
    return [json.loads(x) for x in (root / "frames.jsonl").read_text().splitlines() if x.strip()]


def _write_records(root: Path, records: list[dict]) -> None:
    root.mkdir(parents=True, exist_ok=True)
    (root / "frames.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))


def _comparable(doc: dict) -> dict:
    """The result without what differs between two runs of one route: timings and the job's file URLs."""
    return {k: v for k, v in doc.items() if k not in ("timings", "files")}


@pytest.fixture
def data_root(tmp_path: Path) -> Path:
    """``$SEMMAP_DATA`` of the test server: ``drives/route`` (a folder), ``drives/route.tar.gz``, and
    ``drives/in-place`` (frames.jsonl and truth.jsonl) whose frames name ``drives/route``'s images by
    absolute paths, as the CamVid route names the shared label images."""
    root = tmp_path / "shared"
    route = _simulate(root / "drives" / "route")
    (root / "drives" / "route.tar.gz").write_bytes(route_archive(route))
    images = ("labels", "disparity")
    records = [{**r, **{k: str((route / r[k]).resolve()) for k in images}} for r in _records(route)]
    _write_records(root / "drives" / "in-place", records)
    (root / "drives" / "in-place" / "truth.jsonl").write_text((route / "truth.jsonl").read_text())
    return root


def _post(
    c: httpx.Client, *, path: str | None = None, upload: tuple[str, bytes] | None = None, **data: str
) -> httpx.Response:
    form = {**SETTINGS, **data, **({"path": path} if path is not None else {})}
    return c.post("/api/jobs/communities", data=form, files={"file": upload} if upload else None)


def _run(c: httpx.Client, **kw: object) -> dict:
    r = _post(c, **kw)  # type: ignore[arg-type]
    assert r.status_code == 202, r.text
    return wait_for_job(c, r.json()["job"])


def test_a_path_job_gives_the_uploads_result_without_copying_the_route(start_server, tmp_path, data_root) -> None:
    server = start_server(env={"SEMMAP_DATA": str(data_root)})
    c = server.client()
    route = data_root / "drives" / "route"
    upload = route_archive(route)
    uploaded = _run(c, upload=("route.tar.gz", upload))
    assert uploaded["state"] == "done", uploaded
    want = _comparable(c.get(f"/api/jobs/{uploaded['id']}/result").json())
    # Each given path and the path the job keeps (normalised as written, not resolved).
    kept = {"drives/route": "drives/route", "./drives/route/": "drives/route",
            "drives/../drives/route": "drives/../drives/route", "drives/route.tar.gz": "drives/route.tar.gz",
            "drives/in-place": "drives/in-place"}  # fmt: skip
    for given, path in kept.items():
        row = _run(c, path=given)
        assert row["state"] == "done", (given, row)
        assert row["path"] == path
        assert row["filename"] is None and row["settings"] == {"algorithm": "louvain", "resolution": 1.0, "seed": 3}
        got = c.get(f"/api/jobs/{row['id']}/result").json()
        assert _comparable(got) == want, given
        # The job kept its pictures (thumbnails read the route's label images in place).
        assert c.get(got["files"]["similarity.png"]).status_code == 200
    listed = c.get("/api/jobs", params={"kind": "communities"}).json()
    assert [r["path"] for r in listed][0] == "drives/in-place"
    # In place: the only stored blob is the upload, and no route file was copied into the data folder.
    blobs = [p.name for p in (server.data / "blobs").iterdir()]
    assert blobs == [hashlib.sha256(upload).hexdigest() + ".tar.gz"]
    kept_names = {p.name for p in server.data.rglob("*")}
    assert "frames.jsonl" not in kept_names and not kept_names & {p.name for p in (route / "labels").iterdir()}


def test_each_refused_path_names_the_field(start_server, tmp_path, data_root) -> None:
    outside = _simulate(tmp_path / "outside" / "route", n_frames=30)
    (data_root / "out").symlink_to(outside)
    (data_root / "dangling").symlink_to(tmp_path / "outside" / "nothing")
    (data_root / "loop").symlink_to(data_root / "loop")
    server = start_server(env={"SEMMAP_DATA": str(data_root)})
    c = server.client()
    archive = ("route.tar.gz", route_archive(data_root / "drives" / "route"))
    neither = "file: missing: upload a route archive as file, or name a server-side route in path"
    absolute = str(data_root / "drives" / "route")
    refused = [
        ({"path": "drives/route", "upload": archive},
         "path: give either file (an uploaded route archive) or path, not both"),
        ({}, neither),
        ({"path": "  "}, neither),
        ({"path": "/etc"}, "path: '/etc' is absolute; give it relative to the server's data root"),
        ({"path": absolute}, f"path: {absolute!r} is absolute; give it relative to the server's data root"),
        ({"path": "../outside/route"}, "path: '../outside/route' leads outside the server's data root"),
        ({"path": "drives/../../outside/route"},
         "path: 'drives/../../outside/route' leads outside the server's data root"),
        ({"path": "out"}, "path: 'out' leads outside the server's data root"),
        ({"path": "out/labels"}, "path: 'out/labels' leads outside the server's data root"),
        ({"path": "dangling"}, "path: 'dangling' leads outside the server's data root"),
        ({"path": "loop"}, "path: 'loop' is not a usable path"),
        ({"path": "a\x00b"}, "path: 'a\\x00b' is not a usable path"),
        ({"path": "a" * 300}, f"path: {'a' * 300!r} is not a usable path"),
        ({"path": "drives/nope"}, "path: 'drives/nope' does not exist under the server's data root"),
        ({"path": "drives"}, "path: 'drives' holds no frames.jsonl (not an urban route folder)"),
        ({"path": "drives/route/frames.jsonl"},
         "path: 'drives/route/frames.jsonl' is neither a route folder nor a .zip/.tar.gz route archive"),
    ]
    for kw, message in refused:
        r = _post(c, **kw)  # type: ignore[arg-type]
        assert (r.status_code, r.json()["detail"]) == (422, message), kw
    # Path errors come before the settings' own, and the settings are still checked for a good path.
    r = _post(c, path="drives/route", graph="complete")
    assert r.status_code == 422 and r.json()["detail"].startswith("graph: Input should be 'dense' or 'knn'")
    assert c.get("/api/jobs").json() == [], "no refused request left a job"

    # Inside the root, but its frames name images outside it: an absolute path, or a symbolic link.
    records = [{k: v for k, v in r.items() if k != "disparity"} for r in _records(outside)]
    leaky = data_root / "drives" / "leaky"
    _write_records(leaky, [{**records[0], "labels": str(outside / records[0]["labels"])}, *records[1:2]])
    (leaky / "labels").mkdir()
    (leaky / records[1]["labels"]).symlink_to(outside / records[1]["labels"])
    row = _run(c, path="drives/leaky")
    assert row["state"] == "failed"
    assert row["error"] == (
        f"drives/leaky/frames.jsonl:1: labels: {outside / records[0]['labels']} leads outside the server's data root\n"
        f"drives/leaky/frames.jsonl:2: labels: {records[1]['labels']} leads outside the server's data root"
    )

    # An upload may not name server files either: its images must be inside the archive.
    named = tmp_path / "named"
    _write_records(named, [{**records[0], "labels": str(outside / records[0]["labels"])}])
    row = _run(c, upload=("named.tar.gz", route_archive(named)))
    image = outside / records[0]["labels"]
    assert (row["state"], row["error"]) == (
        "failed", f"named.tar.gz/frames.jsonl:1: labels: {image} leads outside the uploaded archive")

    # Without a data root (SEMMAP_DATA unset) the server reads no path at all.
    plain = start_server(tmp_path / "plain", env={"SEMMAP_DATA": ""})
    with plain.client() as c2:
        r = _post(c2, path="drives/route")
        assert (r.status_code, r.json()["detail"]) == (
            422, "path: server-side routes are off (the server has no data root; set SEMMAP_DATA)")


@pytest.mark.parametrize("bad_lines", [(2,), (2, 4)], ids=["one-bad-record", "two-bad-records"])
def test_a_malformed_route_fails_as_its_upload_does(start_server, tmp_path, data_root, bad_lines) -> None:
    bad = data_root / "drives" / "bad"
    records = _records(_simulate(bad, seed=1, n_frames=30))
    for n in bad_lines:
        del records[n]["t"]
    _write_records(bad, records)
    with tarfile.open(data_root / "drives" / "bad.tar.gz", "w:gz") as tar:
        tar.add(bad, arcname="route")
    server = start_server(env={"SEMMAP_DATA": str(data_root)})
    c = server.client()
    uploaded = _run(c, upload=("bad-route.tar.gz", route_archive(bad)))
    by_folder = _run(c, path="drives/bad")
    by_archive = _run(c, path="drives/bad.tar.gz")
    assert uploaded["state"] == by_folder["state"] == by_archive["state"] == "failed"
    lines = [f"frames.jsonl:{n + 1}: t: Field required" for n in bad_lines]
    assert uploaded["error"] == "\n".join(f"bad-route.tar.gz/{x}" for x in lines)
    assert by_folder["error"] == "\n".join(f"drives/bad/{x}" for x in lines)
    assert by_archive["error"] == "\n".join(f"drives/bad.tar.gz/{x}" for x in lines)


def test_a_path_job_survives_a_restart(start_server, tmp_path, data_root, tour_archive) -> None:
    from mapping.config import UrbanConfig
    from mapping.urban.pipeline import run_communities

    data = tmp_path / "data"
    # Two slowed log replays hold both job threads, so the path job is still queued at the kill.
    first = start_server(data, env={"SEMMAP_DATA": str(data_root), "SEMMAP_LOG_BATCH_PAUSE_SECONDS": "3"})
    c = first.client()
    blockers = occupy_job_threads(c, tour_archive)
    r = _post(c, path="drives/route")
    assert r.status_code == 202, r.text
    job = r.json()["job"]
    # A second queued job whose folder is gone by the restart: it fails naming the path, never lost.
    shutil.copytree(data_root / "drives" / "route", data_root / "drives" / "gone")
    gone = _post(c, path="drives/gone").json()["job"]
    assert [c.get(f"/api/jobs/{j}").json()["state"] for j in (job, gone)] == ["queued", "queued"]
    c.close()
    first.kill9()
    first.stop()
    shutil.rmtree(data_root / "drives" / "gone")

    second = start_server(data, env={"SEMMAP_DATA": str(data_root)})
    with second.client() as c:
        for blocker in blockers:
            c.delete(f"/api/jobs/{blocker}")
        row = wait_for_job(c, job)
        assert row["state"] == "done" and row["path"] == "drives/route", row
        failed = wait_for_job(c, gone)
        assert (failed["state"], failed["error"]) == (
            "failed", "path: 'drives/gone' does not exist under the server's data root")
        got = c.get(f"/api/jobs/{job}/result").json()
    settings = UrbanConfig(algorithm="louvain", resolution=1.0, seed=3)
    want = run_communities(data_root / "drives" / "route", settings=settings)
    assert got["communities"] == want.communities and got["modularity"] == want.modularity


def test_the_jobs_panel_starts_a_path_job(start_server, data_root) -> None:
    from test_tour_page_browser import ARGS, CHROMIUM

    if not CHROMIUM.exists():
        pytest.skip("needs /usr/bin/chromium (scripts/test.sh installs it)")
    from playwright.sync_api import expect, sync_playwright
    from service_helpers import TOKEN

    server = start_server(env={"SEMMAP_DATA": str(data_root)})
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.goto(f"{server.base}/#token={TOKEN}")
            # Refused: the server's detail verbatim in the form's error line, and no job listed.
            page.fill("#cj-path", "../elsewhere")
            page.click("#cj-start")
            expect(page.locator("#cj-error")).to_have_text("path: '../elsewhere' leads outside the server's data root")
            page.fill("#cj-path", "")
            page.click("#cj-start")
            expect(page.locator("#cj-error")).to_have_text(
                "file: missing: upload a route archive as file, or name a server-side route in path")
            expect(page.locator("#cj-list li")).to_have_count(0)
            # Accepted: the job is listed under its path and runs to done.
            page.fill("#cj-path", "drives/route")
            page.select_option("#cj-algorithm", "louvain")
            page.click("#cj-start")
            expect(page.locator("#cj-error")).to_have_text("")
            item = page.locator("#cj-list li").first
            expect(item.locator(".cj-name")).to_have_text("drives/route")
            expect(item).to_have_attribute("data-state", "done", timeout=60_000)
            job = item.get_attribute("data-job")
        finally:
            browser.close()
    with server.client() as c:
        row = c.get(f"/api/jobs/{job}").json()
    assert (row["path"], row["filename"], row["settings"]["algorithm"]) == ("drives/route", None, "louvain")
