"""One door for every input: :func:`open_events` dispatches on what a path is.

| path | reader |
| --- | --- |
| folder with ``tour.jsonl``, or a ``tour.jsonl`` file | :func:`mapping.io.tour_log.read_tour` |
| ``.zip`` / ``.tar.gz`` / ``.tgz`` / ``.tar`` of a tour folder | safe extraction, then the tour reader |
| ``.clf``, ``.log``, ``.clf.gz``, ``.log.gz`` | :func:`mapping.io.carmen.read_carmen` |
| ``.bag``, ``.mcap``, ``.db3``, folder with ``metadata.yaml`` | :func:`mapping.io.rosbag.read_rosbag` |
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Literal

from mapping.errors import InputError
from mapping.events import AnyEvent
from mapping.io.archive import extract_archive, is_archive
from mapping.io.carmen import PoseSource, read_carmen
from mapping.io.rosbag import BagTopics, is_rosbag, read_rosbag
from mapping.io.tour_log import TOUR_FILE, read_tour

SourceKind = Literal["tour", "archive", "carmen", "rosbag"]
_CARMEN_SUFFIXES = (".clf", ".log", ".clf.gz", ".log.gz")


def source_kind(path: str | Path) -> SourceKind:
    """What ``path`` holds, by its shape and name; :class:`InputError` when it is none of the known inputs."""
    p = Path(path)
    name = p.name.lower()
    if not p.exists():
        raise InputError(str(p), 0, "", "does not exist")
    if p.is_dir():
        if (p / TOUR_FILE).is_file():
            return "tour"
        if is_rosbag(p):
            return "rosbag"
        raise InputError(str(p), 0, "", f"folder holds neither {TOUR_FILE} nor a ROS2 bag (metadata.yaml)")
    if name == TOUR_FILE or name.endswith(".jsonl"):
        return "tour"
    if is_archive(p):
        return "archive"
    if name.endswith(_CARMEN_SUFFIXES):
        return "carmen"
    if is_rosbag(p):
        return "rosbag"
    raise InputError(str(p), 0, "", "unknown input kind (expected a tour folder or archive, a CARMEN log or a ROS bag)")


def open_events(
    path: str | Path,
    *,
    pose_source: PoseSource = "odom",
    topics: BagTopics | Mapping[str, str] | None = None,
    image_dir: str | Path | None = None,
    errors: list[InputError] | None = None,
    decode_images: bool = False,
    extract_dir: str | Path | None = None,
    bad_frames: list[InputError] | None = None,
) -> Iterator[AnyEvent]:
    """The typed events of any supported input, in time order.

    ``pose_source`` applies to CARMEN logs, ``topics`` and ``image_dir`` to bags (images are
    skipped with a warning without ``image_dir``). ``errors`` selects collect-all mode (see
    :mod:`mapping.io.tour_log`). Archives are extracted into ``extract_dir``, or into a
    temporary folder removed when the iterator is exhausted or closed (image files named by
    its events are then gone: pass ``extract_dir`` to keep them). With a ``bad_frames`` list, a camera
    frame that is missing or does not decode is named there and skipped, and reading goes on (tour logs,
    archives and bags alike).
    """
    kind = source_kind(path)
    if kind == "tour":
        yield from read_tour(path, errors=errors, decode_images=decode_images, bad_frames=bad_frames)
    elif kind == "carmen":
        yield from read_carmen(path, pose_source=pose_source, errors=errors)
    elif kind == "rosbag":
        yield from read_rosbag(path, topics=topics, image_dir=image_dir, errors=errors, bad_frames=bad_frames)
    elif extract_dir is not None:
        yield from _read_archive(Path(path), Path(extract_dir), errors=errors, decode_images=decode_images,
                                 bad_frames=bad_frames)
    else:
        with tempfile.TemporaryDirectory(prefix="semmap-tour-") as tmp:
            yield from _read_archive(Path(path), Path(tmp), errors=errors, decode_images=decode_images,
                                     bad_frames=bad_frames)


def _read_archive(
    archive: Path, dest: Path, *, errors: list[InputError] | None, decode_images: bool,
    bad_frames: list[InputError] | None = None,
) -> Iterator[AnyEvent]:
    folder = extract_archive(archive, dest)
    # Errors name the member inside the archive, not the temporary folder it was unpacked to.
    member = (folder / TOUR_FILE).relative_to(dest).as_posix()
    yield from read_tour(folder, errors=errors, decode_images=decode_images, label=f"{archive}/{member}",
                         bad_frames=bad_frames)
