"""Bad camera frames of tour folders and archives: named (file, line, field) and skipped, the rest read on."""

from __future__ import annotations

import json
import tarfile
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from mapping.errors import InputError
from mapping.io.sources import open_events


def _tour(root: Path) -> Path:
    (root / "images").mkdir(parents=True)
    Image.fromarray(np.full((8, 8, 3), 120, np.uint8)).save(root / "images" / "a.png")
    (root / "images" / "cut.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00" * 20)
    (root / "images" / "empty.jpg").write_bytes(b"")
    lines = [{"t": 0.0, "type": "odometry", "x": 0.0, "y": 0.0, "theta": 0.0},
             {"t": 0.1, "type": "image", "file": "images/cut.png"},
             {"t": 0.2, "type": "image", "file": "images/a.png"},
             {"t": 0.3, "type": "image", "file": "images/empty.jpg"},
             {"t": 0.4, "type": "image", "file": "images/gone.png"},
             {"t": 0.5, "type": "odometry", "x": 0.1, "y": 0.0, "theta": 0.0}]
    (root / "tour.jsonl").write_text("".join(json.dumps(r) + "\n" for r in lines))
    return root


def test_bad_frames_of_a_tour_folder_are_named_and_skipped(tmp_path: Path) -> None:
    tour = _tour(tmp_path / "tour")
    skipped: list[InputError] = []
    events = list(open_events(tour, decode_images=True, bad_frames=skipped))
    f = tour / "tour.jsonl"
    assert [str(e).split(" (")[0] for e in skipped] == [
        f"{f}:2: file: images/cut.png does not decode as an image",
        f"{f}:4: file: images/empty.jpg does not decode as an image",
        f"{f}:5: file: images/gone.png does not exist",
    ]
    assert [e.type for e in events] == ["odometry", "image", "odometry"]
    # Without the list the first bad frame stops a fail-fast read, as the contract says for bad records.
    with pytest.raises(InputError, match=r"tour.jsonl:2: file: images/cut.png does not decode"):
        list(open_events(tour, decode_images=True))


def test_bad_frames_of_an_archive_name_the_member(tmp_path: Path) -> None:
    tour = _tour(tmp_path / "tour")
    archive = tmp_path / "t.tar.gz"
    with tarfile.open(archive, "w:gz") as tar:
        tar.add(tour, arcname="tour")
    skipped: list[InputError] = []
    events = list(open_events(archive, decode_images=True, bad_frames=skipped))
    assert [e.location.file for e in skipped] == [f"{archive}/tour/tour.jsonl"] * 3
    assert [e.line for e in skipped] == [2, 4, 5]
    assert sum(e.type == "image" for e in events) == 1
