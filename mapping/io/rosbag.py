"""ROS bags (ROS1 ``.bag``, ROS2 bag folders, ``.mcap``) as the typed event stream, via ``rosbags``.

No ROS install is needed: ``rosbags.highlevel.AnyReader`` registers every message type from
the connections' embedded definitions (so ``tf2_msgs/msg/TFMessage`` in the Freiburg bags
works), falling back to the ``LATEST`` type store for bags without them.

Mapping: ``sensor_msgs/LaserScan`` → scan, ``nav_msgs/Odometry`` → odometry (yaw from the
quaternion), ``sensor_msgs/Image`` and ``CompressedImage`` → image (frame written as PNG into
``image_dir``, named by the hash of its bytes; the event's ``file`` is relative to
``image_dir``'s parent, so ``image_dir=TOUR/images`` makes a tour folder), ``std_msgs/String``
→ utterance. Events are sorted by ``header.stamp`` (String has none: bag time).
The laser mounting comes from ``/tf_static`` (base → laser frame) as ``laser_pose``.

Deviations, all with a warning: a NaN range becomes "no return" (``Infinity``); a scan whose
``angle_max`` disagrees with its beam count keeps ``angle_min`` + i·``angle_increment`` and
drops ``angle_max`` (the Freiburg clinic bag has such scans).
"""

from __future__ import annotations

import hashlib
import io
import struct
import warnings
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError

from mapping.errors import InputError, raise_or_collect
from mapping.events import (
    AnyEvent,
    ImageEvent,
    OdometryEvent,
    ScanEvent,
    UtteranceEvent,
    input_error_from_validation,
)
from mapping.geometry import compose, quaternion_to_yaw

MSGTYPES: dict[str, str] = {
    "scan": "sensor_msgs/msg/LaserScan",
    "odom": "nav_msgs/msg/Odometry",
    "image": "sensor_msgs/msg/Image",
    "compressed_image": "sensor_msgs/msg/CompressedImage",
    "utterance": "std_msgs/msg/String",
    "tf_static": "tf2_msgs/msg/TFMessage",
}
_BASE_FRAMES = ("base_link", "base_footprint", "base")
#: ROS1 md5 sums of the standard definitions the fast decoders below assume.
_ROS1_FAST_DIGESTS = {
    "sensor_msgs/msg/LaserScan": "90c7ef2dc6895d81024acba2ac42f369",
    "nav_msgs/msg/Odometry": "cd5e73d190d741a2f92e81eda573aca7",
}


class BagTopics(BaseModel):
    """Topic per role. A role whose topic is absent from the bag falls back to the topic of its type
    with the most messages; set a role to ``""`` to ignore it."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    scan: str = "/scan"
    odom: str = "/odom"
    image: str = "/camera/image_raw"
    compressed_image: str = "/camera/image_raw/compressed"
    utterance: str = "/utterance"
    tf_static: str = "/tf_static"
    #: The one camera stream (an Image or a CompressedImage topic). Unset, and neither ``image`` nor
    #: ``compressed_image`` named: the first camera topic, ``/camera/image_raw``, ``/camera/image_raw/compressed``,
    #: else the first camera topic by name. ``""`` = no images.
    camera: str | None = None


def is_rosbag(path: Path) -> bool:
    """A ROS1 ``.bag``, an ``.mcap`` file, or a ROS2 bag folder (``metadata.yaml`` inside)."""
    if path.is_dir():
        return (path / "metadata.yaml").is_file()
    return path.suffix in {".bag", ".mcap", ".db3"}


def _stamp(header: Any) -> float:
    return float(header.stamp.sec) + float(header.stamp.nanosec) * 1e-9


def read_rosbag(
    path: str | Path,
    *,
    topics: BagTopics | Mapping[str, str] | None = None,
    image_dir: str | Path | None = None,
    errors: list[InputError] | None = None,
    bad_frames: list[InputError] | None = None,
) -> Iterator[AnyEvent]:
    """Yield the events of a bag sorted by ``header.stamp``.

    ``errors=None`` fails fast (the events read so far are yielded, then the error raised);
    a list collects every bad message. An unreadable bag is an :class:`InputError` naming it.
    Bad messages are named ``file: topic#k.field: reason`` (``k`` counts from 1 per topic).
    With a ``bad_frames`` list, a camera frame that does not decode (zero size, unsupported encoding,
    damaged compressed data) is appended there and skipped, whatever the ``errors`` mode: the rest of
    the bag is read on.
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    p = Path(path)
    where = str(p)
    if not p.exists():
        raise InputError(where, 0, "", "does not exist")
    chosen = topics if isinstance(topics, BagTopics) else BagTopics.model_validate(dict(topics or {}))
    # Topics the caller named must exist; defaults may fall back to auto-detection by type.
    explicit = set(topics.keys()) if isinstance(topics, Mapping) else set(chosen.model_fields_set)
    img_dir = Path(image_dir) if image_dir is not None else None
    collected: list[tuple[float, int, AnyEvent]] = []
    pending: InputError | None = None
    counts: dict[str, int] = {}
    try:
        with AnyReader([p], default_typestore=get_typestore(Stores.LATEST)) as reader:
            roles = _pick_connections(reader.connections, chosen, explicit, where)
            laser_poses = _LaserPoses(reader, roles)
            notes: dict[str, int] = {}
            wanted = [c for role, cs in roles.items() if role != "tf_static" for c in cs]
            role_of = {c.id: role for role, cs in roles.items() for c in cs}
            fast = {c.id for c in wanted if not reader.is2 and _ROS1_FAST_DIGESTS.get(c.msgtype) == c.digest}
            for conn, bag_ns, raw in reader.messages(connections=wanted):
                k = counts[conn.topic] = counts.get(conn.topic, 0) + 1
                try:
                    ev = _ros1_fast(conn.msgtype, raw, laser_poses, notes) if conn.id in fast else None
                    if ev is None:
                        msg = reader.deserialize(raw, conn.msgtype)
                        ev = _convert(role_of[conn.id], msg, bag_ns, laser_poses, img_dir, notes)
                except InputError as err:
                    named = InputError(where, 0, f"{conn.topic}#{k}" + _dot(err.field), err.reason)
                    if bad_frames is not None and role_of[conn.id] in _CAMERA_ROLES:
                        bad_frames.append(named)
                    else:
                        raise_or_collect(named, errors)
                    continue
                except ValidationError as exc:
                    e = input_error_from_validation(exc, file=where, line=0)
                    raise_or_collect(InputError(where, 0, f"{conn.topic}#{k}" + _dot(e.field), e.reason), errors)
                    continue
                if ev is not None:
                    collected.append((ev.t, len(collected), ev))
            for note, n in notes.items():
                warnings.warn(f"{where}: {n} {note}", stacklevel=2)
    except InputError as err:
        pending = err
    except Exception:  # rosbags raises many kinds on corrupt input; all mean "bad file", said in words below
        pending = InputError(where, 0, "", f"cannot read bag: {_bag_problem(p, sum(counts.values()))}")
    if pending is not None and errors is not None:
        errors.append(pending)
        pending = None
    collected.sort(key=lambda r: (r[0], r[1]))
    for rec in collected:
        yield rec[2]
    if pending is not None:
        raise pending


#: The first bytes of each bag file format, and its name.
_MAGIC = {
    ".bag": (b"#ROSBAG V2.0\n", "a ROS1 bag (it does not start with '#ROSBAG V2.0')"),
    ".mcap": (b"\x89MCAP0\r\n", "an MCAP file (it does not start with the MCAP magic bytes)"),
    ".db3": (b"SQLite format 3\x00", "a ROS2 SQLite bag (it is not an SQLite database)"),
}
_DAMAGED = {
    ".bag": "truncated or damaged: the index a ROS1 bag ends with is missing or unreadable (rosbag reindex rebuilds it)",
    ".mcap": "truncated or damaged: the footer an MCAP file ends with is missing or unreadable",
}


def _bag_problem(path: Path, n_read: int) -> str:
    """What is wrong with a bag the reader failed on, from the file itself (the library's exception text names
    internals and absolute paths)."""
    if n_read:
        return f"damaged after {n_read} messages"
    if path.is_dir():
        return "the folder's metadata.yaml or one of its storage files is missing or damaged"
    try:
        with path.open("rb") as fh:
            head = fh.read(16)
    except OSError:
        return "the file cannot be opened"
    if not head:
        return "the file is empty"
    suffix = path.suffix.lower()
    magic, kind = _MAGIC.get(suffix, (b"", ""))
    if magic and not head.startswith(magic):
        return f"not {kind}"
    return _DAMAGED.get(suffix, "truncated or damaged")


def _dot(field: str) -> str:
    return ("" if field.startswith("[") else ".") + field if field else ""


_CAMERA_ROLES = ("image", "compressed_image")


def _pick_camera(conns: list[Any], chosen: BagTopics, explicit: set[str], where: str) -> dict[str, list[Any]] | None:
    """The camera roles' connections when one camera stream is read (see :attr:`BagTopics.camera`); ``None``
    when the caller named the ``image`` / ``compressed_image`` roles instead."""
    if chosen.camera is None and explicit & set(_CAMERA_ROLES):
        return None
    role_of = {MSGTYPES[r]: r for r in _CAMERA_ROLES}
    cams = [c for c in conns if c.msgtype in role_of]
    topics = sorted({c.topic for c in cams})
    if chosen.camera == "":
        return {}
    if chosen.camera is not None:
        if chosen.camera not in topics:
            raise InputError(where, 0, "topics.camera", f"no Image or CompressedImage topic {chosen.camera!r} in the "
                             f"bag (has {topics})")
        topic = chosen.camera
    elif not topics:
        return {}
    else:
        topic = next((t for t in (chosen.image, chosen.compressed_image) if t in topics), topics[0])
    picked = [c for c in cams if c.topic == topic]
    return {role_of[picked[0].msgtype]: picked}


def _pick_connections(conns: list[Any], chosen: BagTopics, explicit: set[str], where: str) -> dict[str, list[Any]]:
    camera = _pick_camera(conns, chosen, explicit, where)
    out: dict[str, list[Any]] = dict(camera or {})
    for role, msgtype in MSGTYPES.items():
        if camera is not None and role in _CAMERA_ROLES:
            continue
        topic = getattr(chosen, role)
        if topic == "" and role in explicit:
            continue
        of_type = [c for c in conns if c.msgtype == msgtype]
        named = [c for c in of_type if c.topic == topic]
        if named:
            out[role] = named
        elif role in explicit:
            have = sorted({c.topic for c in of_type})
            raise InputError(where, 0, f"topics.{role}", f"no {msgtype} topic {topic!r} in the bag (has {have})")
        elif of_type:
            by_topic: dict[str, int] = {}
            for c in of_type:
                by_topic[c.topic] = by_topic.get(c.topic, 0) + c.msgcount
            best = max(sorted(by_topic), key=lambda t: by_topic[t])
            out[role] = [c for c in of_type if c.topic == best]
    return out


class _LaserPoses:
    """Laser mounting per scan frame from ``/tf_static``: the chain from the base frame to the laser frame."""

    def __init__(self, reader: Any, roles: dict[str, list[Any]]) -> None:
        self.parent: dict[str, tuple[str, np.ndarray]] = {}
        self.base: str | None = None
        self.cache: dict[str, tuple[float, float, float]] = {}
        tf_conns = roles.get("tf_static", [])
        if tf_conns:
            for conn, _, raw in reader.messages(connections=tf_conns):
                for tr in reader.deserialize(raw, conn.msgtype).transforms:
                    q = tr.transform.rotation
                    yaw = quaternion_to_yaw(q.x, q.y, q.z, q.w)
                    pose = np.array([tr.transform.translation.x, tr.transform.translation.y, yaw])
                    self.parent[tr.child_frame_id.lstrip("/")] = (tr.header.frame_id.lstrip("/"), pose)
        odom_conns = roles.get("odom", [])
        if odom_conns and self.parent:
            for conn, _, raw in reader.messages(connections=odom_conns):
                self.base = reader.deserialize(raw, conn.msgtype).child_frame_id.lstrip("/")
                break

    def __call__(self, frame: str) -> tuple[float, float, float]:
        frame = frame.lstrip("/")
        if frame not in self.cache:
            self.cache[frame] = self._resolve(frame)
        return self.cache[frame]

    def _resolve(self, frame: str) -> tuple[float, float, float]:
        chain: list[tuple[str, np.ndarray]] = []  # (parent, pose of child in parent), laser first
        cur, seen = frame, {frame}
        while cur in self.parent:
            par, pose = self.parent[cur]
            chain.append((par, pose))
            if par in seen:
                break
            seen.add(par)
            cur = par
        ancestors = [par for par, _ in chain]
        if not ancestors:
            return (0.0, 0.0, 0.0)
        if self.base in ancestors:
            stop = ancestors.index(self.base)
        else:
            named = [i for i, a in enumerate(ancestors) if a in _BASE_FRAMES]
            stop = named[0] if named else len(ancestors) - 1
        pose = np.zeros(3)
        for _, step in reversed(chain[: stop + 1]):
            pose = compose(pose, step)
        return (float(pose[0]), float(pose[1]), float(pose[2]))


def _convert(
    role: str,
    msg: Any,
    bag_ns: int,
    laser_poses: _LaserPoses,
    img_dir: Path | None,
    notes: dict[str, int],
) -> AnyEvent | None:
    if role == "scan":
        return _scan(msg, laser_poses, notes)
    if role == "odom":
        pos, q = msg.pose.pose.position, msg.pose.pose.orientation
        return OdometryEvent(t=_stamp(msg.header), x=pos.x, y=pos.y, theta=quaternion_to_yaw(q.x, q.y, q.z, q.w))
    if role == "utterance":
        return UtteranceEvent(t=bag_ns * 1e-9, text=msg.data)
    if role in ("image", "compressed_image"):
        if img_dir is None:
            notes["image messages skipped: no image_dir given"] = notes.get("image messages skipped: no image_dir given", 0) + 1
            return None
        png = _png_bytes(msg, compressed=role == "compressed_image")
        name = hashlib.sha256(png).hexdigest()[:20] + ".png"
        img_dir.mkdir(parents=True, exist_ok=True)
        target = img_dir / name
        if not target.exists():
            target.write_bytes(png)
        return ImageEvent(t=_stamp(msg.header), file=f"{img_dir.name}/{name}")
    return None


def _ros1_fast(msgtype: str, raw: bytes, laser_poses: _LaserPoses, notes: dict[str, int]) -> AnyEvent | None:
    """Decode the two bulk ROS1 types straight from their bytes (≈3x faster than the generic deserializer).

    Returns ``None`` (caller falls back to ``rosbags``) when the bytes do not fit the layout.
    """
    try:
        sec, nsec, n_frame = struct.unpack_from("<III", raw, 4)
        t = sec + nsec * 1e-9
        o = 16 + n_frame
        if msgtype == "nav_msgs/msg/Odometry":
            (n_child,) = struct.unpack_from("<I", raw, o)
            x, y, _z, qx, qy, qz, qw = struct.unpack_from("<7d", raw, o + 4 + n_child)
            return OdometryEvent(t=t, x=x, y=y, theta=quaternion_to_yaw(qx, qy, qz, qw))
        frame = raw[16:o].decode("utf-8")
        amin, amax, inc, _ti, _st, rmin, rmax, n = struct.unpack_from("<7fI", raw, o)
        ranges = np.frombuffer(raw, dtype="<f4", count=n, offset=o + 32)
    except (struct.error, ValueError, UnicodeDecodeError):
        return None
    return _scan_event(t, frame, amin, amax, inc, rmin, rmax, ranges, laser_poses, notes)


def _scan(msg: Any, laser_poses: _LaserPoses, notes: dict[str, int]) -> ScanEvent:
    return _scan_event(
        _stamp(msg.header), msg.header.frame_id, float(msg.angle_min), float(msg.angle_max),
        float(msg.angle_increment), float(msg.range_min), float(msg.range_max), msg.ranges, laser_poses, notes,
    )  # fmt: skip


def _scan_event(
    t: float, frame: str, amin: float, amax: float, inc: float, rmin: float, rmax: float,
    raw_ranges: Any, laser_poses: _LaserPoses, notes: dict[str, int],
) -> ScanEvent:  # fmt: skip
    ranges = np.asarray(raw_ranges, dtype=np.float64)
    nan = np.isnan(ranges)
    if nan.any():
        ranges = np.where(nan, np.inf, ranges)
        notes["scans had NaN ranges, read as no return"] = notes.get("scans had NaN ranges, read as no return", 0) + 1
    angle_max: float | None = amax
    if inc != 0.0 and ranges.size and round((amax - amin) / inc) + 1 != ranges.size:
        angle_max = None
        key = "scans had angle_max inconsistent with their beam count; angle_max dropped"
        notes[key] = notes.get(key, 0) + 1
    return ScanEvent(
        t=t,
        angle_min=amin,
        angle_increment=inc,
        angle_max=angle_max,
        range_min=rmin,
        range_max=rmax,
        ranges=ranges,
        laser_pose=laser_poses(frame),
    )


_RAW_MODES = {
    "rgb8": ("RGB", 3, False),
    "bgr8": ("RGB", 3, True),
    "rgba8": ("RGBA", 4, False),
    "bgra8": ("RGBA", 4, True),
    "mono8": ("L", 1, False),
    "8uc1": ("L", 1, False),
    "8uc3": ("RGB", 3, True),  # OpenCV's default channel order is BGR
}


def _png_bytes(msg: Any, *, compressed: bool) -> bytes:
    from PIL import Image, UnidentifiedImageError

    if compressed:
        if len(msg.data) == 0:
            raise InputError("", 0, "data", "zero bytes: an empty compressed frame")
        try:
            with Image.open(io.BytesIO(bytes(msg.data))) as im:
                im.load()
                frame = im.copy()
        except (UnidentifiedImageError, OSError) as exc:
            raise InputError("", 0, "data", f"does not decode as an image ({exc})") from None
    else:
        enc = msg.encoding.lower()
        h, w, step = int(msg.height), int(msg.width), int(msg.step)
        data = np.asarray(msg.data, dtype=np.uint8)
        if h * w == 0:
            raise InputError("", 0, "height" if h == 0 else "width", f"zero-size image ({w}x{h})")
        if enc in ("mono16", "16uc1"):
            if data.size < h * step or step < 2 * w:
                raise InputError("", 0, "data", f"{data.size} bytes do not hold a {w}x{h} {enc} image (step {step})")
            arr16 = data[: h * step].reshape(h, step)[:, : 2 * w].copy().view(">u2" if msg.is_bigendian else "<u2")
            frame = Image.fromarray(arr16.astype(np.uint16))
        elif enc in _RAW_MODES:
            _, ch, swap = _RAW_MODES[enc]
            if h * w == 0 or data.size < h * step or step < w * ch:
                raise InputError("", 0, "data", f"{data.size} bytes do not hold a {w}x{h} {enc} image (step {step})")
            arr = data[: h * step].reshape(h, step)[:, : w * ch].reshape(h, w, ch)
            if swap:
                arr = arr[:, :, [2, 1, 0, 3][:ch]]
            frame = Image.fromarray(np.ascontiguousarray(arr[:, :, 0] if ch == 1 else arr))
        else:
            raise InputError("", 0, "encoding", f"{msg.encoding!r} is not supported (supported: "
                             f"{', '.join(sorted([*_RAW_MODES, 'mono16', '16uc1']))})")
    buf = io.BytesIO()
    frame.save(buf, format="PNG")
    return buf.getvalue()


