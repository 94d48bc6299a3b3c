"""A finished community job: REST localisation (equal to ``semmap localise``), its pictures, its viser viewer."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import cv2
import httpx
import msgspec
import numpy as np
import pytest
import viser
import websockets
import zstandard
from service_helpers import ROOT, ServerProcess, route_archive, wait_for_job

SETTINGS = {"algorithm": "louvain", "resolution": "1.0", "seed": "3"}


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[ServerProcess, str, Path, dict]]:
    """A real ``semmap serve`` that has run one community job on a 3-area synthetic route."""
    from mapping.urban.synthetic_route import simulate_route

    tmp = tmp_path_factory.mktemp("communities")
    root = tmp / "route"
    simulate_route(root, rng=np.random.default_rng(0), n_frames=120, n_areas=3, width=160, height=120)
    server = ServerProcess(tmp / "data")
    try:
        c = server.client()
        r = c.post("/api/jobs/communities", files={"file": ("route.tar.gz", route_archive(root))}, data=SETTINGS)
        assert r.status_code == 202, r.text
        job = r.json()["job"]
        row = wait_for_job(c, job)
        assert row["state"] == "done", row
        yield server, job, root, c.get(f"/api/jobs/{job}/result").json()
    finally:
        server.stop()


def _semmap(*args: str) -> str:
    done = subprocess.run([sys.executable, "-m", "mapping.cli", *args], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_rest_localisation_equals_the_cli(finished, tmp_path: Path) -> None:
    server, job, root, result = finished
    # The same map, made by the CLI from the same route and settings.
    out = tmp_path / "res" / "result.json"
    _semmap("communities", str(root), "--out", str(out), "--algorithm", "louvain", "--resolution", "1.0", "--seed", "3")
    assert json.loads(out.read_text())["communities"] == result["communities"]
    first = json.loads((root / "frames.jsonl").read_text().splitlines()[0])
    camera = json.dumps(first["camera"])
    # A route frame from the middle of each community, and one mirrored frame the route never saw.
    by_comm: dict[int, list[str]] = {}
    for name, comm in result["communities"].items():
        by_comm.setdefault(comm, []).append(name)
    names = [frames[len(frames) // 2] for frames in by_comm.values()]
    labels = [root / "labels" / f"{n}.png" for n in names]
    disparity = [root / "disparity" / f"{n}.png" for n in names]
    mirrored = tmp_path / "mirrored.png"
    cv2.imwrite(str(mirrored), cv2.imread(str(labels[1]), cv2.IMREAD_UNCHANGED)[:, ::-1])
    mirrored_disp = tmp_path / "mirrored_disp.png"
    cv2.imwrite(str(mirrored_disp), cv2.imread(str(disparity[1]), cv2.IMREAD_UNCHANGED)[:, ::-1])
    labels.append(mirrored)
    disparity.append(mirrored_disp)
    cli = [json.loads(x) for x in _semmap("localise", str(out), *map(str, labels), *(
        a for d in disparity for a in ("--disparity", str(d))), "--camera", camera).splitlines()]  # fmt: skip

    c = server.client()
    files = [("labels", (p.name, p.read_bytes(), "image/png")) for p in labels]
    files += [("disparity", (p.name, p.read_bytes(), "image/png")) for p in disparity]
    r = c.post(f"/api/jobs/{job}/localise", files=files, data={"camera": camera})
    assert r.status_code == 200, r.text
    rest = r.json()["frames"]
    assert [x["frame"] for x in rest] == [p.name for p in labels]
    strip = lambda rows: [{k: v for k, v in x.items() if k != "frame"} for x in rows]  # noqa: E731
    assert strip(rest) == strip(cli)
    # Route frames land in their own community (the map is right, not only equal).
    assert [x["community"] for x in rest[: len(names)]] == list(by_comm)
    # Without depth the same route answers too (Case 2 then sees no metric distances: another descriptor).
    r = c.post(f"/api/jobs/{job}/localise", files=files[:1], data={"k": "5"})
    assert r.status_code == 200 and len(r.json()["frames"]) == 1


def test_rest_localisation_errors_name_the_file_or_field(finished, tmp_path: Path) -> None:
    server, job, root, _ = finished
    c = server.client()
    lab = (root / "labels" / "000005.png").read_bytes()
    disp = (root / "disparity" / "000005.png").read_bytes()
    camera = json.dumps(json.loads((root / "frames.jsonl").read_text().splitlines()[0])["camera"])
    rgb = cv2.imencode(".png", np.zeros((120, 160, 3), np.uint8))[1].tobytes()
    small = cv2.imencode(".png", np.zeros((60, 80), np.uint16))[1].tobytes()

    def post(files: list, data: dict | None = None, job_id: str = job) -> httpx.Response:
        return c.post(f"/api/jobs/{job_id}/localise", files=files, data=data or {})

    cases = [
        (post([("labels", ("notes.txt", b"hello"))]), 422, "labels: notes.txt: cannot decode as an image"),
        (post([("labels", ("colour.png", rgb))]), 422, "labels: colour.png: not a one-channel label image"),
        (post([("labels", ("a.png", lab)), ("labels", ("b.png", lab)), ("disparity", ("d.png", disp))], {"camera": camera}),
         422, "disparity: 1 image(s) for 2 label image(s)"),
        (post([("labels", ("a.png", lab)), ("disparity", ("d.png", disp))]), 422, "camera: disparity needs a camera"),
        (post([("labels", ("a.png", lab))], {"camera": '{"fx": -1}'}), 422, "camera: fx: Input should be greater than 0"),
        (post([("labels", ("a.png", lab)), ("disparity", ("small.png", small))], {"camera": camera}),
         422, "disparity: small.png: image size (80, 60) differs from its label image's (160, 120)"),
        (post([("labels", ("a.png", lab))], job_id="feedbeef0000"), 404, "job_id: no job 'feedbeef0000'"),
        (post([]), 422, "labels"),
    ]  # fmt: skip
    for r, status, start in cases:
        assert r.status_code == status and r.json()["detail"].startswith(start), (r.status_code, r.text)


def test_result_keeps_pictures(finished) -> None:
    from mapping.urban.figures import community_colours

    server, job, _root, result = finished
    c = server.client()
    files = result["files"]
    assert {"similarity.png", "route.png", "result.index.npz"} <= set(files)
    n = len(result["communities"])
    membership = np.array(list(result["communities"].values()))

    def png(name: str) -> np.ndarray:
        r = c.get(files[name])
        assert r.status_code == 200 and r.headers["content-type"] == "image/png", r.text
        return cv2.cvtColor(cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)

    sim = png("similarity.png")
    assert sim.shape == (n + 12, n + 12, 3)
    # The community strip along the top is each frame's community colour, in time order.
    assert (sim[0, 12:] == community_colours(membership)).all()
    route = png("route.png").reshape(-1, 3)
    for colour in community_colours(np.arange(membership.max() + 1)):
        assert (route == colour).all(axis=1).any()
    thumbs = [name for name in files if name.startswith("thumbs/")]
    assert len(thumbs) == 4 * (membership.max() + 1)
    # An encoded "../" reaches the route (a plain one the client would normalise away) and is refused.
    escape = c.get(f"/api/jobs/{job}/files/..%2F..%2Fsemmap.sqlite3")
    assert escape.status_code == 404 and escape.json()["detail"].startswith("name: job"), escape.text
    assert httpx.get(server.base + files["route.png"]).status_code == 401


def _decode_window(message: bytes) -> tuple[list[dict], list[memoryview]]:
    """One viser websocket message: zstd-compressed msgpack of messages, then 8-byte aligned raw buffers."""
    inner_len = int.from_bytes(message[:8], "little")
    comp_len = int.from_bytes(message[8:16], "little")
    inner = msgspec.msgpack.decode(zstandard.ZstdDecompressor().decompress(message[16 : 16 + comp_len], max_output_size=inner_len))
    buffers, offset = [], 16 + comp_len
    for size in inner["binaryBufferLengths"]:
        offset += (8 - offset % 8) % 8
        buffers.append(memoryview(message)[offset : offset + size])
        offset += size
    return list(inner["messages"]), buffers


def _array(value: dict, buffers: list[memoryview]) -> np.ndarray:
    return np.frombuffer(buffers[value["__binary_index"]], dtype=np.dtype(value["dtype"]))


def test_viewer_shows_the_route_coloured_by_community(finished) -> None:
    from mapping.urban.figures import community_colours

    server, job, _root, result = finished
    c = server.client()
    v = c.get(f"/api/jobs/{job}/viewer")
    assert v.status_code == 200, v.text
    v = v.json()
    n = len(result["communities"])
    assert v["url"].startswith(f"/api/jobs/{job}/viewer/?ticket=") and v["frames"] == n
    anon = httpx.Client(base_url=server.base)
    assert anon.get(f"/api/jobs/{job}/viewer/").status_code == 401
    page = anon.get(v["url"])
    assert page.status_code == 200 and "<html" in page.text.lower()
    assert f"Path=/api/jobs/{job}/viewer;" in page.headers["set-cookie"]
    ticket = v["url"].split("ticket=", 1)[1]

    async def scene() -> dict[str, dict]:
        url = f"ws://127.0.0.1:{server.port}/api/jobs/{job}/viewer"  # where the viser client connects
        headers = {"Cookie": f"semmap_job_viewer={ticket}"}
        found: dict[str, dict] = {}
        async with websockets.connect(url, subprotocols=[f"viser-v{viser.__version__}"], additional_headers=headers,  # type: ignore[list-item]
                                      max_size=None) as ws:  # fmt: skip
            while "/route/frames" not in found or "images" not in found:
                messages, buffers = _decode_window(await asyncio.wait_for(ws.recv(), timeout=10))
                for m in messages:
                    if m.get("type") == "PointCloudMessage" and m.get("name") == "/route/frames":
                        props = m["props"]
                        found["/route/frames"] = {"points": _array(props["points"], buffers).copy(),
                                                  "colors": _array(props["colors"], buffers).copy()}  # fmt: skip
                    if m.get("type") in ("GuiImageMessage", "ImageMessage"):
                        found.setdefault("images", {"count": 0})["count"] += 1
                    if "Camera" in str(m.get("type")):
                        found.setdefault("camera", {})[m["type"]] = m
                if any(m.get("type") == "ReplayDoneMessage" for m in messages):
                    break
        return found

    got = asyncio.run(scene())
    points = got["/route/frames"]["points"].reshape(-1, 3)
    colours = got["/route/frames"]["colors"].reshape(-1, 3)
    membership = np.array(list(result["communities"].values()))
    assert len(points) == n and (colours == community_colours(membership)).all()
    # The similarity matrix (GUI image and textured plane) and 4 thumbnails per community.
    assert got["images"]["count"] == 2 + 4 * (membership.max() + 1)
    # Clients start above the whole route looking at its centre (not at viser's default, inside the points).
    xy = points[:, :2].astype(float)
    centre, span = (xy.min(axis=0) + xy.max(axis=0)) / 2, float(np.ptp(xy, axis=0).max())
    cam = got["camera"]
    assert np.allclose(cam["SetCameraLookAtMessage"]["look_at"], [*centre, 0.0], atol=1e-3 * span)
    assert cam["SetCameraPositionMessage"]["position"][2] >= span

    async def refused() -> None:
        url = f"ws://127.0.0.1:{server.port}/api/jobs/{job}/viewer"
        async with websockets.connect(url, subprotocols=[f"viser-v{viser.__version__}"]) as ws:  # type: ignore[list-item]
            await ws.recv()

    with pytest.raises((websockets.exceptions.ConnectionClosed, websockets.exceptions.InvalidStatus)):
        asyncio.run(refused())


CHROMIUM = Path("/usr/bin/chromium")


@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (scripts/test.sh installs it)")
def test_viewer_opens_in_a_browser(finished) -> None:
    """The real viser client, from the ticketed URL alone: it connects through the proxy and shows our GUI."""
    from playwright.sync_api import expect, sync_playwright

    server, job, _root, result = finished
    url = server.client().get(f"/api/jobs/{job}/viewer").json()["url"]
    args = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking"]
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=args, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(server.base + url)
            n, k = len(result["communities"]), max(result["communities"].values()) + 1
            expect(page.get_by_text(f"{n} frames, {k} communities").first).to_be_visible(timeout=30_000)
            expect(page.get_by_text("community 0 (").first).to_be_visible()
        finally:
            browser.close()
