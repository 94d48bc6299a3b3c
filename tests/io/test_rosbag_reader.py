"""ROS bag reader on bags the tests write with rosbags' writers (ROS2 MCAP/sqlite, ROS1)."""

from __future__ import annotations

import io
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

from mapping.errors import InputError
from mapping.events import ImageEvent, OdometryEvent, ScanEvent, UtteranceEvent
from mapping.geometry import yaw_to_quaternion
from mapping.io.rosbag import read_rosbag

TS2 = get_typestore(Stores.ROS2_HUMBLE)
TS1 = get_typestore(Stores.ROS1_NOETIC)
# Noetic's store lacks tf2_msgs (as the Freiburg bags need): register it from its definition, as they embed it.
TS1.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))


def _msgs(ts: Any, *, ros1: bool, n_scans: int = 3, frame: str = "laser") -> list[tuple[str, str, int, Any]]:
    """(topic, msgtype, bag time ns, message) of a small tour; written out of stamp order on purpose."""
    T = ts.types
    Time = T["builtin_interfaces/msg/Time"]

    def header(t: float, frame_id: str) -> Any:
        stamp = Time(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))
        return T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame_id) if ros1 else T["std_msgs/msg/Header"](
            stamp=stamp, frame_id=frame_id
        )

    V3, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]

    def quat(yaw: float) -> Any:
        qx, qy, qz, qw = yaw_to_quaternion(yaw)
        return Q(x=qx, y=qy, z=qz, w=qw)

    out: list[tuple[str, str, int, Any]] = []
    tf = T["geometry_msgs/msg/TransformStamped"](
        header=header(100.0, "base_link"), child_frame_id=frame,
        transform=T["geometry_msgs/msg/Transform"](translation=V3(x=0.3, y=0.1, z=0.2), rotation=quat(0.25)),
    )  # fmt: skip
    out.append(("/tf_static", "tf2_msgs/msg/TFMessage", 100_000_000_000, T["tf2_msgs/msg/TFMessage"](transforms=[tf])))
    for i in range(n_scans):
        t = 100.0 + 0.2 * i
        ranges = np.array([1.0, 2.0, np.nan, 4.0, 5.0], dtype=np.float32) + i
        scan = T["sensor_msgs/msg/LaserScan"](
            header=header(t, frame), angle_min=-1.0, angle_max=1.0, angle_increment=0.5, time_increment=0.0,
            scan_time=0.1, range_min=0.1, range_max=10.0, ranges=ranges, intensities=np.array([], dtype=np.float32),
        )  # fmt: skip
        # Bag time runs late by 0.5 s: ordering must follow header.stamp.
        out.append(("/scan", "sensor_msgs/msg/LaserScan", int((t + 0.5) * 1e9), scan))
    cov = np.zeros(36)
    for i in range(4):
        t = 99.95 + 0.2 * i
        pose = T["geometry_msgs/msg/PoseWithCovariance"](
            pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=0.1 * i, y=0.0, z=0.0),
                                             orientation=quat(0.1 * i)), covariance=cov)  # fmt: skip
        twist = T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=V3(x=0, y=0, z=0), angular=V3(x=0, y=0, z=0)), covariance=cov
        )
        odom = T["nav_msgs/msg/Odometry"](header=header(t, "odom"), child_frame_id="base_link", pose=pose, twist=twist)
        out.append(("/odom", "nav_msgs/msg/Odometry", int(t * 1e9), odom))
    rgb = np.zeros((4, 6, 3), dtype=np.uint8)
    rgb[..., 0] = 200  # red in rgb8
    img = T["sensor_msgs/msg/Image"](header=header(100.1, "camera"), height=4, width=6, encoding="rgb8",
                                     is_bigendian=0, step=18, data=rgb.ravel())  # fmt: skip
    out.append(("/camera/image_raw", "sensor_msgs/msg/Image", 100_100_000_000, img))
    buf = io.BytesIO()
    Image.fromarray(np.full((3, 3, 3), 40, dtype=np.uint8)).save(buf, format="JPEG")
    cimg = T["sensor_msgs/msg/CompressedImage"](header=header(100.15, "camera"), format="jpeg",
                                                data=np.frombuffer(buf.getvalue(), dtype=np.uint8))  # fmt: skip
    out.append(("/front/compressed", "sensor_msgs/msg/CompressedImage", 100_150_000_000, cimg))
    out.append(("/utterance", "std_msgs/msg/String", 100_250_000_000, T["std_msgs/msg/String"](data="this is the lab")))
    return out


def write_ros2(path: Path, *, storage: StoragePlugin = StoragePlugin.MCAP, **kw: Any) -> Path:
    with Writer2(path, version=9, storage_plugin=storage) as w:
        conns: dict[str, Any] = {}
        for topic, msgtype, ns, msg in _msgs(TS2, ros1=False, **kw):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=TS2)
            w.write(conns[topic], ns, TS2.serialize_cdr(msg, msgtype))
    return path


def write_ros1(path: Path, **kw: Any) -> Path:
    with Writer1(path) as w:
        conns: dict[str, Any] = {}
        for topic, msgtype, ns, msg in _msgs(TS1, ros1=True, **kw):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=TS1)
            w.write(conns[topic], ns, TS1.serialize_ros1(msg, msgtype))
    return path


def _check_small_tour(events: list[Any], image_root: Path) -> None:
    kinds = [e.type for e in events]
    assert kinds.count("scan") == 3 and kinds.count("odometry") == 4
    assert kinds.count("image") == 1 and kinds.count("utterance") == 1  # one camera stream: /camera/image_raw
    ts = [e.t for e in events]
    assert ts == sorted(ts)  # by header.stamp, not bag time
    scans = [e for e in events if isinstance(e, ScanEvent)]
    assert scans[0].t == pytest.approx(100.0)
    assert scans[0].ranges.tolist() == [1.0, 2.0, math.inf, 4.0, 5.0]  # NaN read as no return
    assert scans[0].angle_max == 1.0 and scans[0].n_beams == 5
    assert scans[0].laser_pose == pytest.approx((0.3, 0.1, 0.25))
    odom = [e for e in events if isinstance(e, OdometryEvent)]
    assert odom[3].pose == pytest.approx([0.3, 0.0, 0.3])
    (utt,) = [e for e in events if isinstance(e, UtteranceEvent)]
    assert utt.text == "this is the lab" and utt.t == pytest.approx(100.25)
    images = [e for e in events if isinstance(e, ImageEvent)]
    assert [e.t for e in images] == pytest.approx([100.1])
    with Image.open(image_root / images[0].file) as im:
        arr = np.asarray(im)
    assert arr.shape == (4, 6, 3) and (arr[..., 0] == 200).all() and (arr[..., 1] == 0).all()
    assert images[0].file.startswith("images/") and images[0].file.endswith(".png")


def test_ros2_mcap_folder_and_file(tmp_path: Path) -> None:
    bag = write_ros2(tmp_path / "tour_bag")
    with pytest.warns(UserWarning, match="1 scans had NaN ranges|3 scans had NaN ranges"):
        events = list(read_rosbag(bag, image_dir=tmp_path / "out" / "images"))
    _check_small_tour(events, tmp_path / "out")
    # The bare .mcap file inside the folder reads the same.
    mcap = next(bag.glob("*.mcap"))
    with pytest.warns(UserWarning):
        again = list(read_rosbag(mcap, image_dir=tmp_path / "out2" / "images"))
    assert [e.to_record() for e in again] == [e.to_record() for e in events]


def test_ros2_sqlite_folder(tmp_path: Path) -> None:
    bag = write_ros2(tmp_path / "sq", storage=StoragePlugin.SQLITE3)
    with pytest.warns(UserWarning):
        events = list(read_rosbag(bag, image_dir=tmp_path / "o" / "images"))
    _check_small_tour(events, tmp_path / "o")


def test_ros1_bag(tmp_path: Path) -> None:
    bag = write_ros1(tmp_path / "tour.bag")
    with pytest.warns(UserWarning):
        events = list(read_rosbag(bag, image_dir=tmp_path / "o" / "images"))
    _check_small_tour(events, tmp_path / "o")


def test_same_frame_is_stored_once_by_content_hash(tmp_path: Path) -> None:
    bag = write_ros2(tmp_path / "b")
    with pytest.warns(UserWarning):
        list(read_rosbag(bag, image_dir=tmp_path / "images"))
        list(read_rosbag(bag, image_dir=tmp_path / "images", topics={"image": "/camera/image_raw",
                                                                    "compressed_image": "/front/compressed"}))
    assert len(list((tmp_path / "images").glob("*.png"))) == 2


def test_images_skipped_without_image_dir(tmp_path: Path) -> None:
    bag = write_ros2(tmp_path / "b")
    with pytest.warns(UserWarning) as caught:
        events = list(read_rosbag(bag))
    assert f"{bag}: 1 image messages skipped: no image_dir given" in [str(w.message) for w in caught]
    assert not any(e.type == "image" for e in events)


def test_explicit_topics_and_missing_topic(tmp_path: Path) -> None:
    bag = write_ros2(tmp_path / "b")
    with pytest.warns(UserWarning):
        events = list(read_rosbag(bag, topics={"utterance": "", "compressed_image": ""}))
    assert not any(e.type in ("utterance", "image") for e in events)
    with pytest.raises(InputError) as info:
        list(read_rosbag(bag, topics={"scan": "/base_scan"}))
    assert str(info.value) == f"{bag}: topics.scan: no sensor_msgs/msg/LaserScan topic '/base_scan' in the bag (has ['/scan'])"


def test_truncated_bag_is_an_input_error(tmp_path: Path) -> None:
    bag = write_ros1(tmp_path / "full.bag")
    cut = tmp_path / "cut.bag"
    data = bag.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError) as info:
        list(read_rosbag(cut))
    assert info.value.file == str(cut) and info.value.line == 0
    assert str(info.value) == (
        f"{cut}: cannot read bag: truncated or damaged: the index a ROS1 bag ends with is missing or unreadable "
        "(rosbag reindex rebuilds it)"
    )


def test_corrupt_mcap_is_an_input_error(tmp_path: Path) -> None:
    bag = write_ros2(tmp_path / "b")
    mcap = next(bag.glob("*.mcap"))
    bad = tmp_path / "bad.mcap"
    data = bytearray(mcap.read_bytes())
    bad.write_bytes(bytes(data[: len(data) // 3]))
    errors: list[InputError] = []
    list(read_rosbag(bad, errors=errors))
    assert [str(e) for e in errors] == [
        f"{bad}: cannot read bag: truncated or damaged: the footer an MCAP file ends with is missing or unreadable"
    ]


def test_not_a_bag(tmp_path: Path) -> None:
    p = tmp_path / "x.bag"
    p.write_bytes(b"this is not a rosbag at all\n" * 10)
    with pytest.raises(InputError) as info:
        list(read_rosbag(p))
    assert str(info.value) == f"{p}: cannot read bag: not a ROS1 bag (it does not start with '#ROSBAG V2.0')"
    p.write_bytes(b"")
    with pytest.raises(InputError) as info:
        list(read_rosbag(p))
    assert str(info.value) == f"{p}: cannot read bag: the file is empty"


def test_scan_without_tf_has_zero_laser_pose(tmp_path: Path) -> None:
    bag = write_ros2(tmp_path / "b", frame="laser_front")
    # tf_static names laser_front too here, so strip it by ignoring the role.
    with pytest.warns(UserWarning):
        events = list(read_rosbag(bag, topics={"tf_static": ""}))
    assert all(e.laser_pose == (0.0, 0.0, 0.0) for e in events if isinstance(e, ScanEvent))
    shutil.rmtree(bag)


def test_ros1_fast_decoder_matches_generic_deserializer(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from rosbags.highlevel import AnyReader

    import mapping.io.rosbag as rosbag_mod

    bag = write_ros1(tmp_path / "t.bag", n_scans=5)
    with AnyReader([bag]) as r:
        digests = {c.msgtype: c.digest for c in r.connections}
    # The writer's standard definitions are the ones the fast path is keyed on, so it is exercised here.
    for msgtype, digest in rosbag_mod._ROS1_FAST_DIGESTS.items():
        assert digests[msgtype] == digest
    with pytest.warns(UserWarning):
        fast = [e.to_record() for e in read_rosbag(bag)]
    monkeypatch.setattr(rosbag_mod, "_ROS1_FAST_DIGESTS", {})
    with pytest.warns(UserWarning):
        generic = [e.to_record() for e in read_rosbag(bag)]
    assert fast == generic and len(fast) == 5 + 4 + 1


def test_validate_mcap_bag_decodes_its_frames(tmp_path: Path) -> None:
    from mapping.io.validation import validate

    bag = write_ros2(tmp_path / "b")
    rep = validate(next(bag.glob("*.mcap")))
    assert rep.ok, rep.errors
    assert rep.kind == "rosbag"
    assert rep.counts == {"image": 1, "odometry": 4, "scan": 3, "utterance": 1}
    assert rep.beams == {5: 3}
    assert rep.odometry_path_length == pytest.approx(0.3)
    assert rep.warnings == [f"{next(bag.glob('*.mcap'))}: 3 scans had NaN ranges, read as no return"]


def test_bag_topics_model_named_topic_must_exist(tmp_path: Path) -> None:
    from mapping.io.rosbag import BagTopics

    bag = write_ros2(tmp_path / "b")
    with pytest.raises(InputError, match=r"topics.odom: no nav_msgs/msg/Odometry topic '/wheels'"):
        list(read_rosbag(bag, topics=BagTopics(odom="/wheels")))


def test_bad_messages_are_named_by_topic_and_index(tmp_path: Path) -> None:
    msgs = _msgs(TS2, ros1=False)
    odoms = [m for m in msgs if m[0] == "/odom"]
    odoms[1][3].pose.pose.position.x = float("nan")
    bad_text = ("/utterance", "std_msgs/msg/String", 100_300_000_000, TS2.types["std_msgs/msg/String"](data=""))
    bag = tmp_path / "bad"
    with Writer2(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns: dict[str, Any] = {}
        for topic, msgtype, ns, msg in [*msgs, bad_text]:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=TS2)
            w.write(conns[topic], ns, TS2.serialize_cdr(msg, msgtype))
    errors: list[InputError] = []
    with pytest.warns(UserWarning):
        events = list(read_rosbag(bag, errors=errors))
    assert [str(e) for e in errors] == [
        f"{bag}: /odom#2.x: Input should be a finite number",
        f"{bag}: /utterance#2.text: String should have at least 1 character",
    ]
    assert [e.type for e in events].count("odometry") == 3
    # Fail-fast: the events before the bad message come out (in stamp order), then the error.
    got: list[Any] = []
    with pytest.raises(InputError, match=r"/odom#2\.x"):
        for ev in read_rosbag(bag):
            got.append(ev)
    assert got and [e.t for e in got] == sorted(e.t for e in got)


def test_camera_topic_option_picks_one_stream(tmp_path: Path) -> None:
    """Default: the first camera topic (/camera/image_raw); ``camera`` names another (of either message type);
    naming both roles reads both streams."""
    bag = write_ros2(tmp_path / "b")
    with pytest.warns(UserWarning):
        front = [e for e in read_rosbag(bag, image_dir=tmp_path / "f" / "images", topics={"camera": "/front/compressed"})
                 if isinstance(e, ImageEvent)]
        both = [e for e in read_rosbag(bag, image_dir=tmp_path / "b2" / "images",
                                       topics={"image": "/camera/image_raw", "compressed_image": "/front/compressed"})
                if isinstance(e, ImageEvent)]
    assert [e.t for e in front] == pytest.approx([100.15])
    with Image.open(tmp_path / "f" / front[0].file) as im:
        assert im.size == (3, 3)
    assert [e.t for e in both] == pytest.approx([100.1, 100.15])
    with pytest.raises(InputError, match=r"topics.camera: no Image or CompressedImage topic '/rear' in the bag "
                                         r"\(has \['/camera/image_raw', '/front/compressed'\]\)"):
        list(read_rosbag(bag, topics={"camera": "/rear"}))


def _bag_with_bad_frames(path: Path) -> Path:
    """The small tour, its camera topic carrying a zero-size frame (#2), an unsupported encoding (#3) and, on the
    compressed topic, bytes that are no image (#2 there) and an empty frame (#3)."""
    T = TS2.types
    Time = T["builtin_interfaces/msg/Time"]

    def header(t: float) -> Any:
        return T["std_msgs/msg/Header"](stamp=Time(sec=int(t), nanosec=int(round((t - int(t)) * 1e9))), frame_id="camera")

    bad = [
        ("/camera/image_raw", "sensor_msgs/msg/Image", 100_200_000_000, T["sensor_msgs/msg/Image"](
            header=header(100.2), height=0, width=6, encoding="rgb8", is_bigendian=0, step=18,
            data=np.zeros(0, dtype=np.uint8))),
        ("/camera/image_raw", "sensor_msgs/msg/Image", 100_300_000_000, T["sensor_msgs/msg/Image"](
            header=header(100.3), height=2, width=2, encoding="yuv422", is_bigendian=0, step=4,
            data=np.zeros(8, dtype=np.uint8))),
        ("/camera/image_raw", "sensor_msgs/msg/Image", 100_350_000_000, T["sensor_msgs/msg/Image"](
            header=header(100.35), height=2, width=2, encoding="mono8", is_bigendian=0, step=2,
            data=np.full(4, 90, dtype=np.uint8))),
        ("/front/compressed", "sensor_msgs/msg/CompressedImage", 100_400_000_000, T["sensor_msgs/msg/CompressedImage"](
            header=header(100.4), format="jpeg", data=np.frombuffer(b"not a jpeg at all", dtype=np.uint8))),
        ("/front/compressed", "sensor_msgs/msg/CompressedImage", 100_450_000_000, T["sensor_msgs/msg/CompressedImage"](
            header=header(100.45), format="jpeg", data=np.zeros(0, dtype=np.uint8))),
    ]
    with Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns: dict[str, Any] = {}
        for topic, msgtype, ns, msg in [*_msgs(TS2, ros1=False), *bad]:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=TS2)
            w.write(conns[topic], ns, TS2.serialize_cdr(msg, msgtype))
    return path


def test_bad_frames_are_named_and_skipped_and_the_rest_is_kept(tmp_path: Path) -> None:
    bag = _bag_with_bad_frames(tmp_path / "bad")
    skipped: list[InputError] = []
    with pytest.warns(UserWarning):
        events = list(read_rosbag(bag, image_dir=tmp_path / "o" / "images", bad_frames=skipped))
    assert [str(e) for e in skipped] == [
        f"{bag}: /camera/image_raw#2.height: zero-size image (6x0)",
        f"{bag}: /camera/image_raw#3.encoding: 'yuv422' is not supported (supported: 16uc1, 8uc1, 8uc3, bgr8, bgra8, "
        "mono16, mono8, rgb8, rgba8)",
    ]
    kinds = [e.type for e in events]
    assert kinds.count("scan") == 3 and kinds.count("odometry") == 4 and kinds.count("utterance") == 1
    assert [e.t for e in events if isinstance(e, ImageEvent)] == pytest.approx([100.1, 100.35])
    # The compressed stream's bad frames, named by their own topic and index.
    skipped = []
    with pytest.warns(UserWarning):
        events = list(read_rosbag(bag, image_dir=tmp_path / "c" / "images", bad_frames=skipped,
                                  topics={"camera": "/front/compressed"}))
    assert [(e.field, e.reason.split(" (")[0]) for e in skipped] == [
        ("/front/compressed#2.data", "does not decode as an image"),
        ("/front/compressed#3.data", "zero bytes: an empty compressed frame"),
    ]
    assert [e.t for e in events if isinstance(e, ImageEvent)] == pytest.approx([100.15])
    # Without the list a bad frame is a bad message like any other: fail-fast names it.
    with pytest.raises(InputError, match=r"/camera/image_raw#2\.height: zero-size image"):
        list(read_rosbag(bag, image_dir=tmp_path / "ff" / "images"))
