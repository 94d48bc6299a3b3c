"""Tour archives: safe extraction (escapes rejected with archive and member named) and open_events dispatch."""

from __future__ import annotations

import io
import stat
import tarfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from mapping.errors import InputError
from mapping.events import OdometryEvent, ScanEvent, UtteranceEvent
from mapping.io.archive import extract_archive
from mapping.io.sources import open_events, source_kind
from mapping.io.tour_writer import write_tour

TOUR_LINES = (
    '{"t":0,"type":"odometry","x":0,"y":0,"theta":0}\n'
    '{"t":0.5,"type":"image","file":"images/a.png"}\n'
    '{"t":1,"type":"utterance","text":"this is the lounge"}\n'
)


def _png() -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.zeros((3, 3), dtype=np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def _zip(path: Path, members: dict[str, bytes], *, links: dict[str, str] | None = None) -> Path:
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
        for name, target in (links or {}).items():
            info = zipfile.ZipInfo(name)
            info.external_attr = (stat.S_IFLNK | 0o777) << 16
            zf.writestr(info, target)
    return path


def _tar(path: Path, members: dict[str, bytes], *, links: dict[str, tuple[str, bytes]] | None = None) -> Path:
    with tarfile.open(path, "w:gz") as tf:
        for name, data in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tf.addfile(info, io.BytesIO(data))
        for name, (target, kind) in (links or {}).items():
            info = tarfile.TarInfo(name)
            info.type = kind
            info.linkname = target
            tf.addfile(info)
    return path


GOOD = {"tour/tour.jsonl": TOUR_LINES.encode(), "tour/images/a.png": b""}


@pytest.fixture()
def good_members() -> dict[str, bytes]:
    return {"tour/tour.jsonl": TOUR_LINES.encode(), "tour/images/a.png": _png()}


def test_zip_and_tgz_tours_read_like_the_folder(tmp_path: Path, good_members: dict[str, bytes]) -> None:
    folder = tmp_path / "plain" / "tour"
    (folder / "images").mkdir(parents=True)
    (folder / "tour.jsonl").write_text(TOUR_LINES)
    (folder / "images" / "a.png").write_bytes(good_members["tour/images/a.png"])
    expected = [e.to_record() for e in open_events(folder)]
    z = _zip(tmp_path / "t.zip", good_members)
    t = _tar(tmp_path / "t.tgz", good_members)
    assert source_kind(z) == "archive" and source_kind(t) == "archive" and source_kind(folder) == "tour"
    assert [e.to_record() for e in open_events(z, decode_images=True)] == expected
    assert [e.to_record() for e in open_events(t, extract_dir=tmp_path / "x")] == expected
    assert (tmp_path / "x" / "tour" / "images" / "a.png").is_file()


def test_errors_inside_archive_name_the_member(tmp_path: Path) -> None:
    z = _zip(tmp_path / "t.zip", {"tour/tour.jsonl": b'{"t":1,"type":"odometry","x":0,"y":0}\n'})
    with pytest.raises(InputError) as info:
        list(open_events(z))
    assert str(info.value) == f"{z}/tour/tour.jsonl:1: theta: missing"


ESCAPES = [
    ("zip_absolute", "zip", {"/etc/evil": b"x"}, None, "/etc/evil: absolute path, outside the extraction folder"),
    ("zip_dotdot", "zip", {"tour/../../evil": b"x"}, None, "tour/../../evil: '..' leads outside the extraction folder"),
    ("zip_symlink_out", "zip", {}, {"tour/images/b.png": "../../../etc/passwd"},
     "tour/images/b.png: is a symbolic link (to '../../../etc/passwd'); archives with links are refused"),
    ("zip_symlink_absolute", "zip", {}, {"tour/x": "/etc/passwd"},
     "tour/x: is a symbolic link (to '/etc/passwd'); archives with links are refused"),
    ("zip_symlink_inside", "zip", {}, {"tour/images/c.png": "a.png"},
     "tour/images/c.png: is a symbolic link (to 'a.png'); archives with links are refused"),
    ("tar_absolute", "tar", {"/tmp/evil": b"x"}, None, "/tmp/evil: absolute path, outside the extraction folder"),
    ("tar_dotdot", "tar", {"../evil": b"x"}, None, "../evil: '..' leads outside the extraction folder"),
    ("tar_symlink_out", "tar", {}, {"tour/link": ("../../secret", tarfile.SYMTYPE)},
     "tour/link: is a symbolic link (to '../../secret'); archives with links are refused"),
    ("tar_symlink_inside", "tar", {}, {"tour/images/c.png": ("a.png", tarfile.SYMTYPE)},
     "tour/images/c.png: is a symbolic link (to 'a.png'); archives with links are refused"),
    ("tar_hardlink_out", "tar", {}, {"tour/hard": ("../secret", tarfile.LNKTYPE)},
     "tour/hard: is a hard link (to '../secret'); archives with links are refused"),
    ("tar_hardlink_inside", "tar", {}, {"tour/hard": ("tour/tour.jsonl", tarfile.LNKTYPE)},
     "tour/hard: is a hard link (to 'tour/tour.jsonl'); archives with links are refused"),
    ("tar_device", "tar", {}, {"tour/dev": ("", tarfile.CHRTYPE)}, "tour/dev: is not a regular file or folder"),
    ("tar_deep", "tar", {"/".join(["d"] * 33) + "/x": b"x"}, None,
     "/".join(["d"] * 33) + "/x: more than 32 path parts"),
]  # fmt: skip


@pytest.mark.parametrize(("name", "fmt", "members", "links", "expected"), ESCAPES, ids=[e[0] for e in ESCAPES])
def test_escaping_members_are_rejected(
    tmp_path: Path, name: str, fmt: str, members: dict[str, bytes], links: dict | None, expected: str
) -> None:
    members = {**GOOD, **members}
    arch = _zip(tmp_path / "a.zip", members, links=links) if fmt == "zip" else _tar(tmp_path / "a.tgz", members, links=links)
    dest = tmp_path / "dest"
    with pytest.raises(InputError) as info:
        extract_archive(arch, dest)
    assert str(info.value) == f"{arch}: {expected}"
    assert not (dest / "tour" / "tour.jsonl").exists()  # nothing extracted before the check
    # The same archive through open_events gives the same error.
    with pytest.raises(InputError) as again:
        list(open_events(arch))
    assert str(again.value) == str(info.value)


def test_duplicate_member_is_refused_and_nothing_is_overwritten(tmp_path: Path) -> None:
    z = tmp_path / "twice.tar"
    with tarfile.open(z, "w") as tf:
        for data in (TOUR_LINES.encode(), b"second copy"):
            info = tarfile.TarInfo("tour/tour.jsonl")
            info.size = len(data)
            tf.addfile(info, io.BytesIO(data))
    with pytest.raises(InputError) as info:
        extract_archive(z, tmp_path / "d")
    assert str(info.value) == f"{z}: tour/tour.jsonl: appears twice in the archive"
    assert (tmp_path / "d" / "tour" / "tour.jsonl").read_text() == TOUR_LINES


def test_archive_without_tour_and_corrupt_archive(tmp_path: Path) -> None:
    z = _zip(tmp_path / "empty.zip", {"readme.txt": b"hi"})
    with pytest.raises(InputError) as info:
        extract_archive(z, tmp_path / "d")
    assert str(info.value) == f"{z}: holds no tour.jsonl"
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"PK\x03\x04 garbage")
    with pytest.raises(InputError) as info2:
        extract_archive(bad, tmp_path / "d2")
    assert str(info2.value) == f"{bad}: cannot read archive (File is not a zip file)"


def test_source_kind_dispatch(tmp_path: Path) -> None:
    write_tour(tmp_path / "t", [OdometryEvent(t=0, x=0, y=0, theta=0)])
    (tmp_path / "a.clf").write_text("")
    (tmp_path / "a.log.gz").write_bytes(b"")
    (tmp_path / "a.bag").write_bytes(b"")
    (tmp_path / "a.mcap").write_bytes(b"")
    (tmp_path / "r2").mkdir()
    (tmp_path / "r2" / "metadata.yaml").write_text("")
    (tmp_path / "what.txt").write_text("")
    kinds = {n: source_kind(tmp_path / n) for n in ["t", "t/tour.jsonl", "a.clf", "a.log.gz", "a.bag", "a.mcap", "r2"]}
    assert kinds == {"t": "tour", "t/tour.jsonl": "tour", "a.clf": "carmen", "a.log.gz": "carmen",
                     "a.bag": "rosbag", "a.mcap": "rosbag", "r2": "rosbag"}  # fmt: skip
    with pytest.raises(InputError) as info:
        source_kind(tmp_path / "what.txt")
    assert str(info.value) == (
        f"{tmp_path / 'what.txt'}: unknown input kind (expected a tour folder or archive, a CARMEN log or a ROS bag)"
    )
    with pytest.raises(InputError) as info2:
        source_kind(tmp_path / "nothing")
    assert str(info2.value) == f"{tmp_path / 'nothing'}: does not exist"


def test_open_events_carmen_pose_source(tmp_path: Path) -> None:
    log = tmp_path / "a.log"
    rng = " ".join(["1.0"] * 181)
    log.write_text(f"ODOM 0 0 0 0 0 0 1.0 h 1.0\nFLASER 181 {rng} 5 5 0 5 5 0 1.5 h 1.5\n")
    by_odom = list(open_events(log))
    by_flaser = list(open_events(log, pose_source="flaser"))
    assert [e.x for e in by_odom if isinstance(e, OdometryEvent)] == [0.0]
    assert [e.x for e in by_flaser if isinstance(e, OdometryEvent)] == [5.0]
    assert all(isinstance(e, ScanEvent) for e in by_odom if e.type == "scan")
    assert not any(isinstance(e, UtteranceEvent) for e in by_flaser)
