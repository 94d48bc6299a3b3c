"""Camera frames end to end on a real server: a model from `semmap train-camera`, frames from a tour archive's
images/, a ROS2 MCAP bag's Image topic and the image upload route become appearance evidence of their nodes'
regions; bad frames are named and skipped, the rest of the log kept."""

from __future__ import annotations

import io
import json
import subprocess
import sys
import tarfile
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scipy import ndimage
from service_helpers import ROOT, ServerProcess, wait_for_job

from mapping.geometry import yaw_to_quaternion


def texture(cls: str, rng: np.random.Generator, size: int = 64) -> np.ndarray:
    """hallway: vertical stripes; room: smooth blobs; open_area: fine grain (grey uint8)."""
    noise = rng.standard_normal((size, size))
    if cls == "hallway":
        x = np.arange(size)[None, :] + rng.uniform(0, 8)
        img = np.sin(2 * np.pi * x / rng.uniform(6, 10)) + 0.5 * ndimage.gaussian_filter(noise, 1.0)
    elif cls == "room":
        img = ndimage.gaussian_filter(noise, rng.uniform(4, 6))
    else:
        img = ndimage.gaussian_filter(noise, 0.7)
    img = (img - img.min()) / (np.ptp(img) + 1e-9)
    return (img * 230 + 10).astype(np.uint8)


@pytest.fixture(scope="module")
def camera_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A camera model trained by the real `semmap train-camera` on a tiny generated folder."""
    root = tmp_path_factory.mktemp("camera")
    rng = np.random.default_rng(3)
    for cls in ("room", "hallway", "open_area"):
        (root / "imgs" / cls).mkdir(parents=True)
        for i in range(10):
            Image.fromarray(texture(cls, rng)).save(root / "imgs" / cls / f"b{i % 2}__{i:02d}.png")
    out = root / "model.json"
    res = subprocess.run([sys.executable, "-m", "mapping.cli", "train-camera", str(root / "imgs"), "--out", str(out),
                          "--holdout-buildings", "b1"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert "held-out (15 images) accuracy 1.000" in res.stdout
    return out


@pytest.fixture(scope="module")
def camera_server(camera_model: Path, tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    s = ServerProcess(tmp_path_factory.mktemp("srv") / "data", env={"SEMMAP_CAMERA_MODEL": str(camera_model)})
    yield s
    s.stop()


@pytest.fixture(scope="module")
def records(tour_records: list[dict]) -> list[dict]:
    """The one-room tour without its simulated appearance events (they would replace the camera classifier)."""
    return [r for r in tour_records if r["type"] != "appearance"]


def _with_frames(records: list[dict], every: int = 8) -> list[dict]:
    """An image event after every ``every``-th scan, naming images/NNN.png."""
    out, k = [], 0
    for r in records:
        out.append(r)
        if r["type"] == "scan" and sum(1 for x in out if x["type"] == "scan") % every == 0:
            out.append({"t": r["t"], "type": "image", "file": f"images/{k:03d}.png"})
            k += 1
    return out


def _archive(path: Path, records: list[dict], frames: dict[str, bytes]) -> Path:
    with tarfile.open(path, "w:gz") as tar:
        for name, data in {"tour.jsonl": "".join(json.dumps(r) + "\n" for r in records).encode(), **frames}.items():
            info = tarfile.TarInfo(f"tour/{name}")
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
    return path


def _png(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(arr).save(buf, format="PNG")
    return buf.getvalue()


def _replay(client, path: Path, **form: str) -> dict:  # type: ignore[no-untyped-def]
    sid = client.post("/api/sessions", json={"particles": 2, "seed": 0, "language": False}).json()["id"]
    with path.open("rb") as fh:
        r = client.post(f"/api/sessions/{sid}/log", files={"file": (path.name, fh)}, data=form)
    assert r.status_code == 202, r.text
    row = wait_for_job(client, r.json()["job"], timeout_s=900)
    assert row["state"] == "done", row
    doc = client.get(f"/api/jobs/{row['id']}/result").json()
    return {"job": row, "map": doc, "session": sid}


def p_hallway(doc: dict) -> float:
    """P(category = hallway) averaged over the map's nodes (each node counts its region's distribution)."""
    weights = [(len(r["nodes"]), r["category"].get("hallway", 0.0)) for r in doc["regions"]]
    return sum(n * p for n, p in weights) / sum(n for n, _ in weights)


def _hallway_tour(records: list[dict], seed: int) -> tuple[list[dict], list[np.ndarray]]:
    """The tour with an image event after every 8th scan, and a hallway texture for each."""
    tour = _with_frames(records)
    rng = np.random.default_rng(seed)
    return tour, [texture("hallway", rng) for _ in range(sum(r["type"] == "image" for r in tour))]


def _replay_and_export(server: ServerProcess, log: Path, **form: str) -> tuple[dict, list[str]]:
    """:func:`_replay` of ``log`` on ``server``, and the type of each record of the session's export."""
    with server.client() as c:
        got = _replay(c, log, **form)
        exported = c.get(f"/api/sessions/{got['session']}/export").text.splitlines()
    return got, [json.loads(line).get("type") for line in exported]


def _assert_log_kept_and_hallway(got: dict, kinds: list[str], records: list[dict], images: int, plain: dict) -> None:
    """Everything else of the log is in the session (every scan, ``images`` frames), and the model's hallway
    frames lean the map's regions to hallway, against the same tour without them."""
    assert kinds.count("scan") == sum(r["type"] == "scan" for r in records)
    assert kinds.count("image") == images
    assert p_hallway(got["map"]) > p_hallway(plain["map"]) + 0.1, (p_hallway(got["map"]), p_hallway(plain["map"]))


@pytest.fixture(scope="module")
def plain(camera_server: ServerProcess, records: list[dict], tmp_path_factory: pytest.TempPathFactory) -> dict:
    path = _archive(tmp_path_factory.mktemp("plain") / "plain.tar.gz", records, {})
    with camera_server.client() as c:
        return _replay(c, path)


def test_tour_archive_frames_move_the_posterior_as_the_model_predicts_and_a_bad_frame_is_named(
    camera_server: ServerProcess, records: list[dict], plain: dict, tmp_path: Path
) -> None:
    tour, textures = _hallway_tour(records, seed=9)
    frames = {f"images/{k:03d}.png": _png(img) for k, img in enumerate(textures)}
    frames["images/002.png"] = b"\x89PNG\r\n\x1a\n" + b"\x00" * 40  # a PNG header, then nothing decodable
    bad_line = next(i for i, r in enumerate(tour, 1) if r.get("file") == "images/002.png")
    got, kinds = _replay_and_export(camera_server, _archive(tmp_path / "frames.tar.gz", tour, frames))
    skipped = got["job"]["skipped_frames"]
    assert len(skipped) == 1 and skipped[0].startswith(
        f"frames.tar.gz/tour/tour.jsonl:{bad_line}: file: images/002.png does not decode as an image"), skipped
    _assert_log_kept_and_hallway(got, kinds, records, len(frames) - 1, plain)


def _mcap(path: Path, records: list[dict], frames: list[np.ndarray | None]) -> Path:
    """The tour as a ROS2 MCAP bag (/scan, /odom, /camera/image_raw rgb8; ``None`` = a zero-size frame)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types

    def header(t: float, frame: str):  # type: ignore[no-untyped-def]
        t += 100.0
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=int((t % 1) * 1e9)),
                                        frame_id=frame)

    cov = np.zeros(36)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {name: w.add_connection(name, mt, typestore=ts) for name, mt in (
            ("/scan", "sensor_msgs/msg/LaserScan"), ("/odom", "nav_msgs/msg/Odometry"),
            ("/camera/image_raw", "sensor_msgs/msg/Image"))}
        k = 0
        for r in records:
            ns = int((r["t"] + 100.0) * 1e9)
            if r["type"] == "odometry":
                qx, qy, qz, qw = yaw_to_quaternion(r["theta"])
                pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=r["x"], y=r["y"], z=0.0),
                                                   orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))
                v = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
                msg = T["nav_msgs/msg/Odometry"](
                    header=header(r["t"], "odom"), child_frame_id="base_link",
                    pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
                    twist=T["geometry_msgs/msg/TwistWithCovariance"](
                        twist=T["geometry_msgs/msg/Twist"](linear=v, angular=v), covariance=cov))
                w.write(conns["/odom"], ns, ts.serialize_cdr(msg, "nav_msgs/msg/Odometry"))
            elif r["type"] == "scan":
                ranges = np.array([np.inf if x is None else x for x in r["ranges"]], dtype=np.float32)
                msg = T["sensor_msgs/msg/LaserScan"](
                    header=header(r["t"], "base_link"), angle_min=r["angle_min"], angle_max=r["angle_max"],
                    angle_increment=r["angle_increment"], time_increment=0.0, scan_time=0.2,
                    range_min=r["range_min"], range_max=r["range_max"], ranges=ranges,
                    intensities=np.array([], dtype=np.float32))
                w.write(conns["/scan"], ns, ts.serialize_cdr(msg, "sensor_msgs/msg/LaserScan"))
            elif r["type"] == "image":
                f = frames[k]
                k += 1
                rgb = np.zeros((0, 0, 3), np.uint8) if f is None else np.repeat(f[..., None], 3, axis=2)
                msg = T["sensor_msgs/msg/Image"](header=header(r["t"], "camera"), height=rgb.shape[0],
                                                 width=rgb.shape[1] if f is not None else 64, encoding="rgb8",
                                                 is_bigendian=0, step=3 * (rgb.shape[1] or 64), data=rgb.ravel())
                w.write(conns["/camera/image_raw"], ns, ts.serialize_cdr(msg, "sensor_msgs/msg/Image"))
    return next(path.glob("*.mcap"))


def test_bag_image_topic_moves_the_posterior_and_a_zero_size_frame_is_named(
    camera_server: ServerProcess, records: list[dict], plain: dict, tmp_path: Path
) -> None:
    tour, textures = _hallway_tour(records, seed=4)
    frames: list[np.ndarray | None] = list(textures)
    frames[3] = None
    bag = _mcap(tmp_path / "tourbag", tour, frames)
    got, kinds = _replay_and_export(camera_server, bag, camera_topic="/camera/image_raw")
    assert got["job"]["skipped_frames"] == [f"{bag.name}: /camera/image_raw#4.height: zero-size image (64x0)"]
    _assert_log_kept_and_hallway(got, kinds, records, len(frames) - 1, plain)


def test_image_route_refuses_frames_that_do_not_decode(camera_server: ServerProcess) -> None:
    with camera_server.client() as c:
        sid = c.post("/api/sessions", json={"particles": 1}).json()["id"]
        r = c.post(f"/api/sessions/{sid}/images", files={"file": ("cut.png", b"\x89PNG\r\n\x1a\n" + b"\x00" * 30)})
        assert r.status_code == 422 and r.json()["detail"].startswith("file: 'cut.png' does not decode as an image")
        r = c.post(f"/api/sessions/{sid}/images", files={"file": ("empty.png", b"")})
        assert r.status_code == 422 and r.json()["detail"] == "file: 'empty.png' is empty (zero bytes)"
        good = c.post(f"/api/sessions/{sid}/images", files={"file": ("ok.png", _png(texture("room", np.random.default_rng(1))))})
        assert good.status_code == 201 and good.json()["file"].endswith(".png")


def test_server_refuses_to_start_with_a_model_that_does_not_load(tmp_path: Path) -> None:
    bad = tmp_path / "laser.json"
    bad.write_text("{}")
    res = subprocess.run([sys.executable, "-m", "mapping.cli", "serve", "--port", "9", "--data", str(tmp_path / "d"),
                          "--camera-model", str(bad)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 2
    assert f"camera_model: Value error, {bad}: not a scene classifier" in res.stderr
